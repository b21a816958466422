"""Height targets from a rendered sample: the persons' height field in pixel units (numpy).

Definition. For a view with planar depth ``z`` (metres), person mask ``m`` and focal length
``f`` (pixels), let ``z_ref`` be the median depth over the persons and ``z_back`` the
largest. One pixel at the persons' distance spans ``s = z_ref / f`` metres. The target is

    h = (z_back - z) / s   inside the mask,   h = 0   outside,

the persons' height in front of a flat background at their back, in units of the pixel
footprint: a gradient magnitude is a slope (1 = 45 degrees), so the same alpha means the
same thing at every resolution. Resampling an image by a factor r multiplies f, hence h,
by r (see :func:`height_target`'s ``scale``). Shared by the trainer and ``relief-eval``.
The silhouette steps (persons against the background, persons against each other) are
kept; Phi1 compresses them in the losses.
"""

from __future__ import annotations

import numpy as np


def height_target(depth: np.ndarray, mask: np.ndarray, focal_px: float, *, scale: float = 1.0) -> np.ndarray:
    """The ``(H, W)`` float32 target height of one view; see the module doc.

    Args:
        depth: ``(H, W)`` planar depth, metres (inf where no surface).
        mask: ``(H, W)`` instance ids or bool; non-zero = person.
        focal_px: the focal length in pixels at the depth map's resolution.
        scale: the factor by which the image will be resampled (the height is in pixels
            of the resampled image).
    """
    person = (np.asarray(mask) > 0) & np.isfinite(depth)
    height = np.zeros(depth.shape, np.float32)
    if not person.any():
        return height
    z = depth[person].astype(np.float64)
    footprint = np.median(z) / focal_px
    height[person] = ((z.max() - z) / footprint * scale).astype(np.float32)
    return height

"""Person masks for photos: a sidecar file, the photo's alpha, or automatic instance masks.

Order of preference: ``<stem>.mask.png`` (in ``--mask-dir`` if given, else beside the
photo; ``<mask-dir>/<stem>.png`` also counts; an RGBA file is read by its alpha), the
photo's alpha channel when it cuts out a figure, then
:class:`relief.persons.PersonSegmenter`, which finds every person and gives each its own
id. A sidecar or alpha mask is binary; its persons are its connected regions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relief.atomic import atomic_path
from relief.io import PNG_COMPRESS_LEVEL, InputError, read_mask
from relief.labels import regions

MASK_SUFFIX = ".mask.png"
INSTANCES_SUFFIX = ".instances.png"


def sidecar_mask_path(photo: Path, mask_dir: Path | None) -> Path | None:
    """The sidecar mask of ``photo`` if one exists; see the module doc for the naming rule."""
    candidates = []
    if mask_dir is not None:
        candidates += [mask_dir / f"{photo.stem}{MASK_SUFFIX}", mask_dir / f"{photo.stem}.png"]
    candidates.append(photo.with_name(f"{photo.stem}{MASK_SUFFIX}"))
    for candidate in candidates:
        if candidate.exists() and candidate.resolve() != photo.resolve():
            return candidate
    return None


class NoPersonFound(InputError):
    """The automatic masks found nobody in a photo (its faces word the fix their own way)."""


def choose_mask(photo_path: Path, rgb: np.ndarray, alpha: np.ndarray | None, *, sidecar: Path | None,
                segmenter_factory) -> tuple[np.ndarray, str]:
    """The persons of one photo as an ``(H, W)`` uint8 instance mask (0 background, k for
    person k) and where it came from (``sidecar:<path>``, ``alpha`` or ``automatic (n persons)``).

    ``sidecar``: the user's mask file for the photo, if any (:func:`sidecar_mask_path`, less
    files a run wrote itself). The photo's alpha counts only when it cuts out a figure
    (:func:`alpha_cutout`).

    Raises:
        InputError: a bad sidecar mask, or no person found.
    """
    shape = rgb.shape[:2]
    if sidecar is not None:
        return regions(read_mask(sidecar, shape)), f"sidecar:{sidecar}"
    if alpha is not None:
        if not (alpha > 0.5).any():
            raise InputError(f"{photo_path}: the alpha channel is fully transparent; remove it or give a mask")
        figure = alpha_cutout(alpha)
        if figure is not None:
            return regions(figure), "alpha"
    instances = segmenter_factory().instances(rgb)
    persons = int(instances.max())
    if persons == 0:
        raise NoPersonFound(f"{photo_path}: no person found; give a mask as {photo_path.stem}{MASK_SUFFIX} (beside "
                            "the photo or in --mask-dir)")
    return instances, f"automatic ({persons} person{'s' if persons > 1 else ''})"


# A cut-out leaves at least this share of the frame transparent; an alpha that is nearly
# opaque everywhere (254 of 255, rounded or faded corners) is not a mask.
CUTOUT_MIN_TRANSPARENT = 0.05
# Masks covering more of the frame than this are probably inverted.
MOST_OF_THE_FRAME = 0.8


def alpha_cutout(alpha: np.ndarray) -> np.ndarray | None:
    """The figure an ``(H, W)`` alpha in [0, 1] cuts out (alpha above a half), or None when it
    cuts out nothing: less than :data:`CUTOUT_MIN_TRANSPARENT` of the frame transparent, or an
    opaque part that reaches all four edges and covers most of the frame (a photo with
    transparent corners or a faded border).

    >>> alpha = np.zeros((10, 10)); alpha[2:, 3:7] = 1.0
    >>> int(alpha_cutout(alpha).sum())
    32
    >>> alpha_cutout(np.full((10, 10), 254 / 255)) is None
    True
    """
    figure = alpha > 0.5
    if 1.0 - figure.mean() < CUTOUT_MIN_TRANSPARENT:
        return None
    if touches_all_edges(figure) and figure.mean() > MOST_OF_THE_FRAME:
        return None
    return figure


def touches_all_edges(mask: np.ndarray) -> bool:
    """Whether a ``(H, W)`` bool mask reaches the top, bottom, left and right edges."""
    return bool(mask[0].any() and mask[-1].any() and mask[:, 0].any() and mask[:, -1].any())


def mask_warnings(mask: np.ndarray) -> list[str]:
    """Warnings about a person mask that is probably wrong (inverted, or the whole frame)."""
    share = float(np.mean(mask))
    warnings = []
    if share > MOST_OF_THE_FRAME:
        warnings.append(f"the mask covers {100 * share:.0f}% of the frame; if it is inverted, make the persons "
                        "non-zero and the background zero")
    elif touches_all_edges(mask):
        warnings.append("the mask touches all four edges of the frame; if it is inverted, make the persons non-zero "
                        "and the background zero")
    return warnings


def write_instances_png(path: str | Path, instances: np.ndarray) -> None:
    """An instance mask as a palette PNG: each pixel's value is its person's id (0 for the
    background), and the palette shows each person in its own colour."""
    from PIL import Image

    image = Image.fromarray(instances.astype(np.uint8), mode="P")
    rng = np.random.default_rng(7)
    palette = (rng.uniform(0.25, 1.0, (256, 3)) * 255).astype(np.uint8)
    palette[0] = 0
    image.putpalette(palette.ravel().tolist())
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)

"""Person masks for photos: a sidecar file, the photo's alpha, or automatic instance masks.

Order of preference: ``<stem>.mask.png`` (in ``--mask-dir`` if given, else beside the
photo; ``<mask-dir>/<stem>.png`` also counts), the photo's alpha channel, then
:class:`relief.persons.PersonSegmenter`, which finds every person and gives each its own
id. A sidecar or alpha mask is binary; its persons are its connected regions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relief.atomic import atomic_path
from relief.io import InputError, read_mask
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


def choose_mask(photo_path: Path, rgb: np.ndarray, alpha: np.ndarray | None, *, mask_dir: Path | None,
                segmenter_factory) -> tuple[np.ndarray, str]:
    """The persons of one photo as an ``(H, W)`` uint8 instance mask (0 background, k for
    person k) and where it came from (``sidecar:<path>``, ``alpha`` or ``automatic (n persons)``).

    Raises:
        InputError: a bad sidecar mask, or no person found.
    """
    shape = rgb.shape[:2]
    sidecar = sidecar_mask_path(photo_path, mask_dir)
    if sidecar is not None:
        return regions(read_mask(sidecar, shape)), f"sidecar:{sidecar}"
    if alpha is not None:
        mask = alpha > 0.5
        if not mask.any():
            raise InputError(f"{photo_path}: the alpha channel is fully transparent; remove it or give a mask")
        return regions(mask), "alpha"
    instances = segmenter_factory().instances(rgb)
    persons = int(instances.max())
    if persons == 0:
        raise InputError(
            f"{photo_path}: no person found; give a mask as {photo_path.stem}{MASK_SUFFIX} or use --mask-dir"
        )
    return instances, f"automatic ({persons} person{'s' if persons > 1 else ''})"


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
        image.save(tmp, format="PNG")

"""Contact sheets of a dataset: photos, height, albedo, mask and normals side by side."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datagen.tonemap import srgb_uint8
from relief import sheets
from relief.shards import Sample, iter_dataset

# Mask ids 1, 2, 3, ... get these colours; background stays black.
MASK_COLOURS = np.array([[0, 0, 0], [230, 80, 60], [70, 160, 230], [250, 200, 60], [120, 220, 120]], np.uint8)


def sample_row(sample: Sample) -> np.ndarray:
    """One ``(H, W * (photos + 4), 3)`` uint8 row: the photos, height, albedo, mask, normals."""
    mask = sample.mask
    height = _height_image(sample.depth if sample.depth is not None else -sample.height, mask)
    albedo = (
        srgb_uint8(np.nan_to_num(sample.albedo.astype(np.float32)))
        if sample.albedo is not None
        else np.zeros_like(sample.photos[0])
    )
    colours = MASK_COLOURS[np.minimum(mask, len(MASK_COLOURS) - 1)]
    normals = sample.normals.astype(np.float32) if sample.normals is not None else np.zeros(mask.shape + (3,))
    # Camera-frame normals face the camera (z < 0); show them as the usual normal-map colours.
    normal_image = np.clip((normals * np.array([0.5, -0.5, -0.5]) + 0.5) * 255, 0, 255).astype(np.uint8)
    normal_image[np.linalg.norm(normals, axis=-1) == 0] = 0
    return np.concatenate([*sample.photos, height, albedo, colours, normal_image], axis=1)


def contact_sheet(root: str | Path, out: str | Path, *, max_rows: int = 12, every: int = 1) -> Path:
    """Write a contact sheet PNG of the first ``max_rows`` samples (every ``every``-th) of a dataset."""
    rows, labels = [], []
    for index, sample in enumerate(iter_dataset(root)):
        if index % every:
            continue
        rows.append([sample_row(sample)])
        labels.append(f"{sample.key}: {', '.join(p['id'] for p in sample.meta['illuminations'])}")
        if len(rows) == max_rows:
            break
    if not rows:
        raise ValueError(f"{root}: no samples to show")
    return sheets.contact_sheet(rows, labels, out)


def photo_sheets(root: str | Path, photos_out: str | Path, targets_out: str | Path, *, count: int = 48,
                 columns: int = 8, seed: int = 0) -> tuple[Path, Path]:
    """``count`` random photos of a dataset in a grid, and the shaded height targets of the same views.

    The views are drawn without replacement from every sample of every shard (seeded), one
    photo of each; the second sheet shows each view's training target
    (:meth:`relief.shards.Sample.height_target`) lit from the upper left, persons only.
    """
    from relief.core import shade

    samples = list(iter_dataset(root))
    if not samples:
        raise ValueError(f"{root}: no samples to show")
    rng = np.random.default_rng(seed)
    chosen = rng.choice(len(samples), size=min(count, len(samples)), replace=False)
    photos, targets, labels = [], [], []
    for index in chosen:
        sample = samples[int(index)]
        photo = int(rng.integers(len(sample.photos)))
        photos.append(sample.photos[photo])
        mask = sample.mask > 0
        targets.append(np.where(mask, shade(sample.height_target().astype(np.float64), elevation_deg=40.0), 0.12))
        labels.append(f"{sample.key} {sample.meta.get('camera', {}).get('framing', '')}")
    rows = lambda tiles: [tiles[i:i + columns] for i in range(0, len(tiles), columns)]  # noqa: E731
    names = [" | ".join(labels[i:i + columns]) for i in range(0, len(labels), columns)]
    return (sheets.contact_sheet(rows(photos), names, photos_out),
            sheets.contact_sheet(rows(targets), names, targets_out))


def face_sheet(root: str | Path, out: str | Path, *, count: int = 12, columns: int = 4, seed: int = 0,
               side: int = 192) -> tuple[Path, float]:
    """Close-ups of ``count`` random head-and-shoulders views' faces, each photo beside its
    shaded height target, enlarged to ``side`` pixels; and the share of all the dataset's
    head-and-shoulders photos in which mediapipe's face detector (trained on real photos)
    finds a face, a measure of faces that look like faces.

    The close-up is the detector's face box, doubled; where it finds none, the top of the
    framed person's mask.
    """
    from PIL import Image

    from relief.core import shade
    from relief.detectors import Detectors

    heads = [s for s in iter_dataset(root) if s.meta.get("camera", {}).get("framing") == "head_shoulders"]
    if not heads:
        raise ValueError(f"{root}: no head-and-shoulders views to show")
    detectors = Detectors()
    boxes = [detectors.faces(np.ascontiguousarray(sample.photos[0])) for sample in heads]
    found = float(np.mean([len(b) > 0 for b in boxes]))
    rng = np.random.default_rng(seed)
    tiles, labels = [], []
    for index in rng.choice(len(heads), size=min(count, len(heads)), replace=False):
        sample, faces = heads[int(index)], boxes[int(index)]
        rows_n, cols_n = sample.mask.shape
        if faces:
            x0, y0, x1, y1 = max(faces, key=lambda b: (b[2] - b[0]) * (b[3] - b[1]))
            size = int(max(16, 2.0 * max(x1 - x0, y1 - y0)))
            top, left = int((y0 + y1) / 2 - size / 2), int((x0 + x1) / 2 - size / 2)
        else:
            person = sample.mask > 0
            rows, cols = np.nonzero(person)
            size = max(16, int(0.5 * (rows.max() - rows.min() + 1)))
            top, left = int(rows.min()), int(np.median(cols) - size / 2)
        top, left = int(np.clip(top, 0, max(0, rows_n - size))), int(np.clip(left, 0, max(0, cols_n - size)))
        crop = np.s_[top:top + size, left:left + size]
        target = np.where(sample.mask > 0, shade(sample.height_target().astype(np.float64), elevation_deg=40.0), 0.12)
        pair = []
        for image in (sample.photos[0][crop], (np.clip(target[crop], 0, 1) * 255).astype(np.uint8)):
            grown = Image.fromarray(image).resize((side, side), Image.Resampling.BICUBIC)
            pair.append(np.asarray(grown.convert("RGB")))
        tiles.append(np.concatenate(pair, axis=1))
        labels.append(sample.key + ("" if faces else " (no face found)"))
    rows_of = [tiles[i:i + columns] for i in range(0, len(tiles), columns)]
    names = [" | ".join(labels[i:i + columns]) for i in range(0, len(labels), columns)]
    return sheets.contact_sheet(rows_of, names, out), found


def _height_image(depth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Persons' depth as brightness (near = bright), normalised over the persons' pixels."""
    image = np.zeros(depth.shape, np.float64)
    people = (mask > 0) & np.isfinite(depth)
    if people.any():
        near, far = np.percentile(depth[people], [1, 99])
        image[people] = np.clip((far - depth[people]) / max(far - near, 1e-6), 0, 1) * 0.85 + 0.15
    return np.repeat((image * 255).astype(np.uint8)[..., None], 3, axis=-1)

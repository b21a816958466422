"""The canvases of a dataset's photos, computed by the same detectors as at prediction
(never from the renders' true bodies, so that training sees the detectors' real errors),
kept beside each shard:

    scene-000000.tar                the shard
    scene-000000.canvas.npz         per photo: face and body depth (float16, pixels) and coverage
    scene-000000.canvas.json        format, version, the shard index's SHA-256, the npz's
                                    SHA-256, per photo the faces found and meshed

The JSON is written last (the commit point), so a shard with a sound JSON has its canvases;
:func:`load_canvases` refuses a canvas whose version is not :data:`CANVAS_VERSION`, whose
shard has changed since (its index's checksum) or whose npz does not match its checksum,
with one line naming the file and the fix (``relief-canvas DATA`` again).
The npz is read with ``allow_pickle=False``.
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path

import numpy as np

from relief.atomic import sha256_of, write_bytes_atomic
from relief.shards import index_path_for

CANVAS_FORMAT = "photo2relief-canvas"
# 1: the face canvas (relief.canvas, face mesh relative to its outline).
# 2: and the body canvas (capsules along the pose model's bones, persons ordered by their feet).
# 3: the body's pose looked for again in two other framings where the first finds none.
CANVAS_VERSION = 3


class CanvasError(ValueError):
    """A canvas file that cannot be used; the message names it and the fix."""


def canvas_paths(shard: str | Path) -> tuple[Path, Path]:
    """The ``.canvas.npz`` and ``.canvas.json`` beside ``shard``."""
    shard = Path(shard)
    return shard.with_name(shard.stem + ".canvas.npz"), shard.with_name(shard.stem + ".canvas.json")


def canvas_problem(shard: str | Path) -> str | None:
    """Why the shard's canvases cannot be used as they are (None when they can)."""
    arrays, record = canvas_paths(shard)
    if not record.is_file():
        return f"{shard}: has no canvases ({record.name}); run relief-canvas on its folder"
    try:
        meta = json.loads(record.read_text())
    except (OSError, ValueError) as error:
        return f"{record}: unreadable ({error}); run relief-canvas on its folder again"
    if meta.get("format") != CANVAS_FORMAT or meta.get("version") != CANVAS_VERSION:
        return (f"{record}: canvas version {meta.get('version')!r}, this photo2relief makes {CANVAS_VERSION}; "
                "run relief-canvas on its folder again")
    if meta.get("shard_index_sha256") != sha256_of(index_path_for(shard)):
        return f"{record}: stale, its shard {Path(shard).name} has changed since; run relief-canvas on its folder again"
    if not arrays.is_file() or sha256_of(arrays) != meta.get("npz_sha256"):
        return f"{arrays}: missing or does not match its checksum; run relief-canvas on its folder again"
    return None


def load_canvases(shard: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """The shard's canvases: ``"<key>.photo<i>.face_depth"`` and ``.body_depth`` ``(H, W)``
    float32, ``.face_covered`` and ``.body_covered`` bool, and the JSON record;
    :class:`CanvasError` when they are missing, stale, of another version or corrupt."""
    problem = canvas_problem(shard)
    if problem:
        raise CanvasError(problem)
    arrays, record = canvas_paths(shard)
    with np.load(arrays, allow_pickle=False) as stored:
        loaded = {name: (stored[name].astype(np.float32) if name.endswith("depth") else stored[name].astype(bool))
                  for name in stored.files}
    return loaded, json.loads(record.read_text())


class ShardCanvases:
    """The canvases of the shards (relief-canvas's files), each shard's loaded on first use."""

    def __init__(self):
        self._shard, self._arrays = None, {}

    def photo(self, shard: str | Path, key: str, photo: int) -> np.ndarray:
        """``(4, H, W)`` float32: the canvases of one photo (:func:`photo_canvas`)."""
        if shard != self._shard:
            self._arrays, _ = load_canvases(shard)
            self._shard = shard
        return photo_canvas(self._arrays, key, photo)


def photo_canvas(arrays: dict[str, np.ndarray], key: str, photo: int) -> np.ndarray:
    """One photo's canvases from :func:`load_canvases`'s arrays, stacked
    in :data:`relief.networks.CANVAS_CHANNELS`' order, ``(4, H, W)`` float32."""
    from relief.networks import CANVAS_CHANNELS

    return np.stack([arrays[f"{key}.photo{photo}.{name}"].astype(np.float32) for name in CANVAS_CHANNELS])


def write_canvases(shard: str | Path, arrays: dict[str, np.ndarray], photos: dict[str, dict]) -> None:
    """Write the shard's canvases: the npz, then the JSON that commits it (both atomically)."""
    npz_path, record_path = canvas_paths(shard)
    buffer = io.BytesIO()
    stored = {name: value.astype(np.float16 if name.endswith("depth") else np.uint8) for name, value in arrays.items()}
    np.savez_compressed(buffer, **stored)
    data = buffer.getvalue()
    write_bytes_atomic(npz_path, data)
    record = {"format": CANVAS_FORMAT, "version": CANVAS_VERSION, "shard": Path(shard).name,
              "shard_index_sha256": sha256_of(index_path_for(shard)), "npz_sha256": hashlib.sha256(data).hexdigest(),
              "photos": photos}
    write_bytes_atomic(record_path, json.dumps(record, indent=1, sort_keys=True).encode())


def shard_canvases(shard: str | Path, segmenter, mesher, poser) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """The canvases of every photo of ``shard``: the face detector's boxes on the sample's
    persons (its true mask: the detector's errors, not the segmenter's, are what training
    should see here) and the face mesh on them; the pose model on each person."""
    from relief.shards import iter_samples

    arrays, photos = {}, {}
    for sample in iter_samples(shard):
        mask = sample.mask > 0
        rows, cols = mask.shape
        for index, photo in enumerate(sample.photos):
            rgb = photo.astype(np.float32) / 255.0
            boxes = [box for box in segmenter.faces(rgb) if _on(mask, box)]
            canvas = mesher.canvas(rgb, boxes)
            body = poser.canvas(photo, sample.mask.astype(np.int64))
            name = f"{sample.key}.photo{index}"
            arrays[f"{name}.face_depth"], arrays[f"{name}.face_covered"] = canvas.depth, canvas.covered
            arrays[f"{name}.body_depth"], arrays[f"{name}.body_covered"] = body.depth, body.covered
            photos[name] = {"faces": len(boxes), "meshed": int(sum(canvas.found)),
                            "boxes": [[round(float(v), 1) for v in box] for box in boxes],
                            "bodies": {str(k): bool(v) for k, v in body.found.items()}, "order": body.order}
    return arrays, photos


def _on(mask: np.ndarray, box) -> bool:
    rows, cols = mask.shape
    row = int(np.clip((box[1] + box[3]) / 2, 0, rows - 1))
    col = int(np.clip((box[0] + box[2]) / 2, 0, cols - 1))
    return bool(mask[row, col])

"""Person masks for photos: a sidecar file, the photo's alpha, or an automatic mask.

Order of preference: ``<stem>.mask.png`` (in ``--mask-dir`` if given, else beside the
photo; ``<mask-dir>/<stem>.png`` also counts), the photo's alpha channel, then
:class:`PersonSegmenter`. The automatic mask runs mediapipe's pose model with segmentation
(offline, CPU; it finds one person per call) repeatedly: each found person is painted out
with the background's colour and the photo searched again, up to four persons.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relief.io import InputError, read_mask
from relief.logs import third_party_quiet

MASK_SUFFIX = ".mask.png"
MAX_PERSONS = 4
DETECTION_SIDE = 640  # photos are searched at about this long side
MIN_PERSON_SHARE = 0.002  # a found region smaller than this share of the photo ends the search
KEY_LANDMARKS = (0, 11, 12, 23, 24)  # mediapipe pose: nose, shoulders, hips
MIN_RELATIVE_SIZE = 0.2  # a further person must cover at least this share of the largest one
MIN_CONFIDENCE = 0.8  # mean segmentation probability over a further person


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


class PersonSegmenter:
    """Automatic person masks with mediapipe 0.10.21's pose model (bundled weights, CPU)."""

    def __init__(self, *, verbose: bool = False):
        self._verbose = verbose
        try:
            import mediapipe as mp
        except ImportError as error:
            raise RuntimeError("automatic masks need mediapipe 0.10.21; run `make example` or install it with "
                               "`pip install --no-deps mediapipe==0.10.21` and the masks extra") from error
        self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=True)

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, int]:
        """``(H, W, 3)`` float RGB in [0, 1] -> ``(H, W)`` bool mask of all persons found, and their count."""
        from PIL import Image

        rows, cols = rgb.shape[:2]
        scale = DETECTION_SIDE / max(rows, cols)
        size = (max(1, round(cols * scale)), max(1, round(rows * scale)))
        work = np.asarray(Image.fromarray((rgb * 255).round().astype(np.uint8)).resize(size, Image.Resampling.BILINEAR)).copy()
        found = np.zeros(work.shape[:2], bool)
        persons, largest = 0, 0.0
        for _ in range(MAX_PERSONS):
            with third_party_quiet(self._verbose):
                result = self._pose.process(work)
            if result.pose_landmarks is None or result.segmentation_mask is None:
                break
            person = _with_landmarks(result.segmentation_mask > 0.5, result.pose_landmarks, ~found)
            share = person.mean()
            # Painted-out persons and clutter give weak, small echoes; real companions in a
            # group photo are not far smaller than the largest person.
            if share < max(MIN_PERSON_SHARE, MIN_RELATIVE_SIZE * largest) or \
                    result.segmentation_mask[person].mean() < MIN_CONFIDENCE:
                break
            largest = max(largest, share)
            found |= person
            persons += 1
            # Paint the person out (with a margin) so that the next call finds someone else.
            background = found if found.all() else ~_dilate(found, 2)
            fill = np.median(work[background], axis=0) if background.any() else np.array([127, 127, 127])
            work[_dilate(found, 6)] = fill.astype(np.uint8)
        mask = np.asarray(Image.fromarray(found.astype(np.uint8) * 255).resize((cols, rows), Image.Resampling.BILINEAR)) > 127
        return mask, persons


def choose_mask(photo_path: Path, rgb: np.ndarray, alpha: np.ndarray | None, *, mask_dir: Path | None,
                segmenter_factory) -> tuple[np.ndarray, str]:
    """The mask of one photo and where it came from (``sidecar:<path>``, ``alpha`` or ``automatic``).

    Raises:
        InputError: a bad sidecar mask, or no person found.
    """
    shape = rgb.shape[:2]
    sidecar = sidecar_mask_path(photo_path, mask_dir)
    if sidecar is not None:
        return read_mask(sidecar, shape), f"sidecar:{sidecar}"
    if alpha is not None:
        mask = alpha > 0.5
        if not mask.any():
            raise InputError(f"{photo_path}: the alpha channel is fully transparent; remove it or give a mask")
        return mask, "alpha"
    mask, persons = segmenter_factory().segment(rgb)
    if persons == 0 or not mask.any():
        raise InputError(f"{photo_path}: no person found; give a mask as {photo_path.stem}{MASK_SUFFIX} or use --mask-dir")
    return mask, f"automatic ({persons} person{'s' if persons > 1 else ''})"


def _with_landmarks(segmentation: np.ndarray, landmarks, free: np.ndarray) -> np.ndarray:
    """The new parts of a segmentation that hold one of the pose's visible body landmarks.

    The segmentation model also marks person-like clutter (flags, posters); keeping only the
    connected regions under the detected skeleton drops it.
    """
    from scipy.ndimage import label

    regions, _ = label(segmentation & free)
    rows, cols = segmentation.shape
    keep, anchored = set(), 0
    for index, point in enumerate(landmarks.landmark):
        if point.visibility < 0.5 or not (0 <= point.x < 1 and 0 <= point.y < 1):
            continue
        region = regions[int(point.y * rows), int(point.x * cols)]
        if region:
            keep.add(int(region))
            anchored += index in KEY_LANDMARKS
    # A real new person has its head or torso (nose, shoulders, hips) in the new region.
    if anchored < 2:
        return np.zeros_like(segmentation)
    return np.isin(regions, list(keep))


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    from scipy.ndimage import binary_dilation

    return binary_dilation(mask, iterations=radius)

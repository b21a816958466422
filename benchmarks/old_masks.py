"""The previous automatic person mask, kept here (not in the package) for the benchmarks'
comparison: the pose model on the whole photo, repeated with each found person painted
out, up to four persons. ``benchmarks/masks.py`` and ``benchmarks/mask_sheet.py`` run it
beside :class:`relief.persons.PersonSegmenter`."""

from __future__ import annotations

import numpy as np

from relief.core.resample import detector_copy, detector_map
from relief.detectors import load_mediapipe
from relief.labels import renumber
from relief.logs import third_party_quiet
from relief.persons import KEY_LANDMARKS, paint_out


class IterativePoseSegmenter:
    """``instances(rgb)``: ``(H, W, 3)`` float RGB in [0, 1] -> ``(H, W)`` uint8 ids."""

    def __init__(self, *, verbose: bool = False):
        mp = load_mediapipe()
        self._verbose = verbose
        with third_party_quiet(verbose):
            self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=True)

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        work, _ = detector_copy(rgb, 640)
        found = np.zeros(work.shape[:2], bool)
        outlines, largest = [], 0.0
        for _ in range(4):
            with third_party_quiet(self._verbose):
                result = self._pose.process(work)
            if result.pose_landmarks is None or result.segmentation_mask is None:
                break
            person = _anchored(result.segmentation_mask > 0.5, result.pose_landmarks, ~found)
            if person is None:
                break
            share = person.mean()
            if share < max(0.002, 0.2 * largest) or result.segmentation_mask[person].mean() < 0.8:
                break
            largest = max(largest, share)
            found |= person
            outlines.append(np.where(person, result.segmentation_mask, 0.0).astype(np.float32))
            work = paint_out(work, found)
        if not outlines:
            return np.zeros(rgb.shape[:2], np.uint8)
        # Each pixel goes to the surest person above 0.5.
        stack = np.stack(outlines)
        labels = renumber(np.where(stack.max(axis=0) > 0.5, stack.argmax(axis=0) + 1, 0))
        rows, cols = rgb.shape[:2]
        return labels if labels.shape == (rows, cols) else detector_map(labels, (cols, rows), nearest=True)


def _anchored(segmentation: np.ndarray, landmarks, free: np.ndarray | None) -> np.ndarray | None:
    """The connected parts of a segmentation that hold the pose's visible landmarks, or None
    when fewer than two of its head and torso landmarks (nose, shoulders, hips) fall on it."""
    from scipy.ndimage import label

    if free is not None:
        segmentation = segmentation & free
    regions, _ = label(segmentation)
    rows, cols = segmentation.shape
    keep, anchored = set(), 0
    for index, point in enumerate(landmarks.landmark):
        if point.visibility < 0.5 or not (0 <= point.x < 1 and 0 <= point.y < 1):
            continue
        region = regions[int(point.y * rows), int(point.x * cols)]
        if region:
            keep.add(int(region))
            anchored += index in KEY_LANDMARKS
    if anchored < 2:
        return None
    return np.isin(regions, list(keep))

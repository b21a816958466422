"""Automatic person instance masks: every person in a photo, each with its own id.

:class:`PersonSegmenter` (the default) finds person candidates first, with the offline
detectors mediapipe 0.10.21 and OpenCV ship: mediapipe's full-range face detector (many
faces, small ones too), OpenCV's HOG people detector (upright full bodies, weights built
in), and the pose model's own person detector run on the whole photo, on three
overlapping vertical windows (groups stand side by side; each window yields its most
prominent person) and on a 3x2 grid of overlapping tiles (small persons: a street).
Each candidate's crop goes through the pose model with segmentation; a candidate counts
when at least two of its head and torso landmarks (nose, shoulders, hips) fall on its
segmentation, and a tile's candidate only when its outline stays off the tile's inner
edges (else it is part of someone larger). The same person found twice (landmark boxes
overlapping by half, or shared landmarks within a fifth of its size) is kept once. The
union of the segmentations is then split between the persons by nearest skeleton (their landmarks joined by mediapipe's bones), which separates touching
persons whose segmentations run into one another. Persons no detector found get one more
chance: regions of mediapipe's selfie segmentation that no found person covers are searched
again by the pose model with the found persons painted out, and what it still cannot place,
if large and sure (a close-up seen from the side or the back, a body cut by the frame),
becomes a person of its own.

Optionally (``network=``), a person network of our own (:mod:`relief.person_net`, trained
on the rendered data's exact instance masks) redraws the persons from the photo and what
the detectors found. It is off by default: the one trained here lost to the detectors
alone on rendered photos and was worse on real ones (docs/benchmarks.md).

Measured against the previous method and these choices in ``benchmarks/masks.py``
(results in docs/benchmarks.md).

:class:`IterativePoseSegmenter` is the previous method (pose on the whole photo, repeated
with found persons painted out), kept for that comparison.

Both return an ``(H, W)`` uint8 instance mask: 0 background, k for person k (numbered
left to right by their centres).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relief.logs import third_party_quiet

DETECTION_SIDE = 768  # photos are searched at about this long side
HOG_SIDE = 480  # HOG runs on a smaller copy (its cost grows with the pixels); the tiles find the small persons
TILES = (3, 2)  # columns, rows of overlapping tiles, each searched for its most prominent person
TILE_OVERLAP = 0.25  # each tile reaches this share of a tile into its neighbours
CROP_SIDE = 384  # each candidate crop is segmented at about this long side
MAX_PERSONS = 12
MIN_PERSON_SHARE = 0.0004  # outlines smaller than this share of the photo are dropped
KEY_LANDMARKS = (0, 11, 12, 23, 24)  # mediapipe pose: nose, shoulders, hips
MIN_CONFIDENCE = 0.7  # mean segmentation probability over a person's outline
SAME_PERSON_IOU = 0.5  # two landmark boxes overlapping this much are one person found twice
FACE_CONFIDENCE = 0.5
HOG_MIN_WEIGHT = 0.5
CLOSE_UP_SHARE = 0.03  # a selfie-segmentation region this large and this sure is a person
CLOSE_UP_CONFIDENCE = 0.8
SEARCH_REGIONS = 4  # unexplained segmentation regions searched again, largest first
SEARCH_MIN_SHARE = 0.002


@dataclass(frozen=True)
class Candidate:
    """A region of the photo that may hold a person: ``(x0, y0, x1, y1)`` in pixels."""

    box: tuple[int, int, int, int]
    source: str


def _load_mediapipe():
    try:
        import mediapipe as mp
    except ImportError as error:
        raise RuntimeError("automatic masks need mediapipe 0.10.21; run `make example` or install it with "
                           "`pip install --no-deps mediapipe==0.10.21` and the masks extra") from error
    return mp


@dataclass
class Person:
    """One person the pose model found: its visible landmarks (``(n, 2)`` x, y in pixels of
    the working copy, with their mediapipe indices) and its segmentation probability there."""

    points: np.ndarray
    indices: np.ndarray
    probability: np.ndarray  # (rows, cols) float32 of the working copy
    confidence: float

    def torso(self) -> float:
        """The person's scale: the spread of its visible landmarks, pixels."""
        return float(max(np.ptp(self.points[:, 0]), np.ptp(self.points[:, 1]), 4.0))

    def same_as(self, other: "Person") -> bool:
        """Whether two finds are one person: their landmarks' boxes overlap by half (this
        holds when the pose model swapped left and right between the two), or their shared
        landmarks lie within a fifth of the person's size of each other."""
        (ax0, ay0), (ax1, ay1) = self.points.min(axis=0), self.points.max(axis=0)
        (bx0, by0), (bx1, by1) = other.points.min(axis=0), other.points.max(axis=0)
        inter = max(0.0, min(ax1, bx1) - max(ax0, bx0)) * max(0.0, min(ay1, by1) - max(ay0, by0))
        union = (ax1 - ax0) * (ay1 - ay0) + (bx1 - bx0) * (by1 - by0) - inter
        if union > 0 and inter / union > SAME_PERSON_IOU:
            return True
        shared, a, b = np.intersect1d(self.indices, other.indices, return_indices=True)
        if len(shared) < 2:
            return False
        distance = np.linalg.norm(self.points[a] - other.points[b], axis=1).mean()
        return bool(distance < 0.2 * min(self.torso(), other.torso()))


class PersonSegmenter:
    """Detection-first instance masks (see the module doc); models load once."""

    def __init__(self, *, verbose: bool = False, network: str | Path | None = None, network_side: int = 256):
        """``network``: a person network's model file (:mod:`relief.person_net`) to redraw
        the detectors' persons with, or None (the default: the one trained here lost to the
        detectors alone, see docs/benchmarks.md); ``network_side``: its long side, pixels."""
        import cv2

        mp = _load_mediapipe()
        self._verbose = verbose
        self._bones = sorted(mp.solutions.pose.POSE_CONNECTIONS)
        with third_party_quiet(verbose):
            self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=True)
            self._faces = mp.solutions.face_detection.FaceDetection(model_selection=1,
                                                                    min_detection_confidence=FACE_CONFIDENCE)
            self._selfie = mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=0)
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        self._network, self._network_side = None, network_side
        if network is not None:
            from relief import person_net

            self._network = person_net.load(network)[0]

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        """``(H, W, 3)`` float RGB in [0, 1] -> ``(H, W)`` uint8 instance mask."""
        labels, probability = self.detect(rgb)
        if self._network is not None:
            from relief import person_net

            labels = person_net.instances(self._network, rgb, probability, labels, self._network_side)
        return _number(labels, rgb.shape[:2])

    def detect(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The detectors' persons on the working copy (long side ``DETECTION_SIDE``): instance
        ids ``(h, w)`` uint8 (not yet numbered or cleaned of fragments) and the person
        probability ``(h, w)`` float32 in [0, 1] they rest on."""
        work, _ = _working_copy(rgb, DETECTION_SIDE)
        persons: list[Person] = []
        for candidate in self._candidates(work):
            self._add(persons, self._person_in(work, candidate.box, whole=candidate.source == "tile"))
        with third_party_quiet(self._verbose):
            selfie = self._selfie.process(work).segmentation_mask
        rows, cols = work.shape[:2]
        labels = _partition(persons, self._bones, (rows, cols))
        # Regions the selfie segmentation marks that no found person covers: each searched
        # again by the pose model, with the found persons painted out.
        if selfie is not None:
            for box in _unexplained_boxes(selfie, labels)[:SEARCH_REGIONS]:
                found = labels > 0
                before = len(persons)
                self._add(persons, self._person_in(_paint_out(work, found), box, free=~found))
                if len(persons) > before:
                    labels = _partition(persons, self._bones, (rows, cols))
        probability = np.max([person.probability for person in persons], axis=0) if persons \
            else np.zeros((rows, cols), np.float32)
        if selfie is not None:
            close_up = self._add_close_ups(selfie, labels)
            probability = np.where(close_up, selfie, probability)
        return labels, probability.astype(np.float32)

    @staticmethod
    def _add_close_ups(probability: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """Persons the pose model cannot place (close-ups seen from the side or the back,
        bodies cut by the frame): large regions of the selfie segmentation that no found
        person covers become persons of their own, in place. Returns where they were added."""
        from scipy.ndimage import label

        regions, count = label((probability > 0.5) & (labels == 0))
        added = np.zeros(labels.shape, bool)
        next_id = int(labels.max()) + 1
        for index in range(1, count + 1):
            region = regions == index
            if region.mean() >= CLOSE_UP_SHARE and probability[region].mean() >= CLOSE_UP_CONFIDENCE and next_id < 255:
                labels[region] = next_id
                added |= region
                next_id += 1
        return added

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, int]:
        """The binary mask of all persons and their count (for callers that want no ids)."""
        labels = self.instances(rgb)
        return labels > 0, int(labels.max())

    def _candidates(self, work: np.ndarray) -> list[Candidate]:
        rows, cols = work.shape[:2]
        candidates = [Candidate((0, 0, cols, rows), "whole photo")]
        with third_party_quiet(self._verbose):
            faces = self._faces.process(work)
        for detection in faces.detections or []:
            box = detection.location_data.relative_bounding_box
            x, y, w, h = box.xmin * cols, box.ymin * rows, box.width * cols, box.height * rows
            # A body below a face: about 3 face widths across and 8 face heights down.
            candidates.append(Candidate(_clip((x - 1.6 * w, y - 0.8 * h, x + 2.6 * w, y + 8.0 * h), cols, rows), "face"))
        # Overlapping windows, each the pose model's search for its most prominent person:
        # groups stand side by side.
        for left in (0.0, 0.3, 0.6):
            candidates.append(Candidate(_clip((left * cols, 0, (left + 0.4) * cols, rows), cols, rows), "window"))
        # Tiles: a person a tenth of the photo tall is too small for the pose model's
        # detector in the whole photo or a window, but not in a tile (streets, wide groups).
        width, height = cols / TILES[0], rows / TILES[1]
        for i in range(TILES[0]):
            for j in range(TILES[1]):
                box = ((i - TILE_OVERLAP) * width, (j - TILE_OVERLAP) * height,
                       (i + 1 + TILE_OVERLAP) * width, (j + 1 + TILE_OVERLAP) * height)
                candidates.append(Candidate(_clip(box, cols, rows), "tile"))
        small, factor = _working_copy(work.astype(np.float32) / 255.0, HOG_SIDE)
        boxes, weights = self._hog.detectMultiScale(small, winStride=(8, 8), padding=(8, 8), scale=1.05)
        for (x, y, w, h), weight in zip(boxes, np.ravel(weights)):
            if weight < HOG_MIN_WEIGHT:
                continue
            x, y, w, h = (v / factor for v in (x, y, w, h))
            candidates.append(Candidate(_clip((x - 0.25 * w, y - 0.1 * h, x + 1.25 * w, y + 1.1 * h), cols, rows), "hog"))
        return candidates

    def _person_in(self, work: np.ndarray, box, free: np.ndarray | None = None, whole: bool = False) -> Person | None:
        """The person the pose model finds in ``box`` of the working copy, or None. With
        ``whole``, a person whose outline reaches an edge of the box inside the photo is
        refused: it is a part of someone larger, whom the other candidates find whole."""
        x0, y0, x1, y1 = box
        crop = work[y0:y1, x0:x1]
        if min(crop.shape[:2]) < 16:
            return None
        crop_scaled, _ = _working_copy(crop.astype(np.float32) / 255.0, CROP_SIDE)
        with third_party_quiet(self._verbose):
            result = self._pose.process(np.ascontiguousarray(crop_scaled))
        if result.pose_landmarks is None or result.segmentation_mask is None:
            return None
        rows, cols = crop.shape[:2]
        probability = _resize(result.segmentation_mask.astype(np.float32), cols, rows)
        if free is not None:
            probability = np.where(free[y0:y1, x0:x1], probability, 0.0)
        if whole and _reaches_inner_edge(probability > 0.5, box, work.shape[:2]):
            return None
        points, indices = [], []
        for index, point in enumerate(result.pose_landmarks.landmark):
            if point.visibility >= 0.5 and 0 <= point.x < 1 and 0 <= point.y < 1 and \
                    probability[int(point.y * rows), int(point.x * cols)] > 0.5:
                points.append((x0 + point.x * cols, y0 + point.y * rows))
                indices.append(index)
        # A real person has its head or torso (nose, shoulders, hips) on its outline.
        if sum(index in KEY_LANDMARKS for index in indices) < 2:
            return None
        full = np.zeros(work.shape[:2], np.float32)
        full[y0:y1, x0:x1] = probability
        confidence = float(probability[probability > 0.5].mean())
        if confidence < MIN_CONFIDENCE:
            return None
        return Person(np.array(points), np.array(indices), full, confidence)

    @staticmethod
    def _add(persons: list[Person], person: Person | None) -> None:
        """Add a person, or keep the surer of two finds of the same person (:meth:`Person.same_as`)."""
        if person is None:
            return
        for index, known in enumerate(persons):
            if known.same_as(person):
                if person.confidence > known.confidence:
                    persons[index] = Person(person.points, person.indices,
                                            np.maximum(known.probability, person.probability), person.confidence)
                else:
                    known.probability = np.maximum(known.probability, person.probability)
                return
        if len(persons) < MAX_PERSONS:
            persons.append(person)


class IterativePoseSegmenter:
    """The previous automatic mask: the pose model on the whole photo, repeated with each
    found person painted out, up to four persons."""

    def __init__(self, *, verbose: bool = False):
        mp = _load_mediapipe()
        self._verbose = verbose
        with third_party_quiet(verbose):
            self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=True)

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        work, _ = _working_copy(rgb, 640)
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
            work = _paint_out(work, found)
        return _assemble(outlines, rgb.shape[:2])

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, int]:
        labels = self.instances(rgb)
        return labels > 0, int(labels.max())


def _working_copy(rgb: np.ndarray, side: int) -> tuple[np.ndarray, float]:
    """``rgb`` (float in [0, 1]) as uint8 with its long side ``side``, and the scale factor."""
    rows, cols = rgb.shape[:2]
    factor = side / max(rows, cols)
    size = (max(1, round(cols * factor)), max(1, round(rows * factor)))
    image = np.clip(np.rint(rgb * 255), 0, 255).astype(np.uint8)
    if size != (cols, rows):
        import cv2

        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR)
    return np.ascontiguousarray(image), factor


def _resize(values: np.ndarray, cols: int, rows: int) -> np.ndarray:
    import cv2

    return cv2.resize(values, (cols, rows), interpolation=cv2.INTER_LINEAR)


def _clip(box, cols: int, rows: int) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = box
    return (int(max(0, x0)), int(max(0, y0)), int(min(cols, x1)), int(min(rows, y1)))


def _anchored(segmentation: np.ndarray, landmarks, free: np.ndarray | None) -> np.ndarray | None:
    """The connected parts of a segmentation that hold the pose's visible landmarks, or None
    when fewer than two of its head and torso landmarks (nose, shoulders, hips) fall on it.

    The segmentation model also marks person-like clutter (flags, posters) and neighbours;
    the skeleton says which region is the person it found.
    """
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


def _reaches_inner_edge(outline: np.ndarray, box, shape: tuple[int, int], margin: int = 2) -> bool:
    """Whether a crop's ``outline`` touches an edge of its ``box`` that is not the photo's."""
    x0, y0, x1, y1 = box
    rows, cols = shape
    return bool((x0 > 0 and outline[:, :margin].any()) or (y0 > 0 and outline[:margin].any())
                or (x1 < cols and outline[:, -margin:].any()) or (y1 < rows and outline[-margin:].any()))


def _paint_out(work: np.ndarray, found: np.ndarray) -> np.ndarray:
    """A copy of the photo with the found persons (and a margin) filled with the background's
    median colour, so that the pose model looks for someone else."""
    from scipy.ndimage import binary_dilation

    if not found.any():
        return work
    background = ~binary_dilation(found, iterations=2)
    fill = np.median(work[background], axis=0) if background.any() else np.array([127, 127, 127])
    painted = work.copy()
    painted[binary_dilation(found, iterations=6)] = fill.astype(np.uint8)
    return painted


def _unexplained_boxes(probability: np.ndarray, labels: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Boxes (with a margin) around the regions of a person segmentation that no found
    person covers, largest first; tiny ones and slivers along found persons are left out."""
    from scipy.ndimage import binary_opening, find_objects, label

    rows, cols = labels.shape
    left = binary_opening((probability > 0.5) & (labels == 0), iterations=3)
    regions, _ = label(left)
    boxes = []
    for index, found in enumerate(find_objects(regions), start=1):
        if found is None:
            continue
        size = int((regions[found] == index).sum())
        if size < SEARCH_MIN_SHARE * rows * cols:
            continue
        y, x = found
        h, w = y.stop - y.start, x.stop - x.start
        boxes.append((size, _clip((x.start - 0.4 * w, y.start - 0.2 * h, x.stop + 0.4 * w, y.stop + 0.2 * h), cols, rows)))
    return [box for _, box in sorted(boxes, reverse=True)]


def _partition(persons: list[Person], bones, shape: tuple[int, int]) -> np.ndarray:
    """Instance ids on the working copy: the union of the persons' segmentations, each
    pixel given to the person whose skeleton is nearest (touching persons, whose
    segmentations run into one another, are split between their skeletons), among those
    whose segmentation is above 0.5 there when any is."""
    import cv2

    rows, cols = shape
    if not persons:
        return np.zeros(shape, np.uint8)
    # Distances at a quarter of the working size: the split needs no finer.
    step = 4
    small = (max(1, cols // step), max(1, rows // step))
    distances, probabilities = [], []
    for person in persons:
        skeleton = np.full((small[1], small[0]), 255, np.uint8)
        lookup = dict(zip(person.indices.tolist(), person.points / step))
        for a, b in bones:
            if a in lookup and b in lookup:
                cv2.line(skeleton, tuple(int(v) for v in lookup[a]), tuple(int(v) for v in lookup[b]), 0, 1)
        for point in lookup.values():
            cv2.circle(skeleton, tuple(int(v) for v in point), 1, 0, -1)
        distances.append(cv2.distanceTransform(skeleton, cv2.DIST_L2, 3))
        probabilities.append(cv2.resize(person.probability, small, interpolation=cv2.INTER_AREA))
    distance, probability = np.stack(distances), np.stack(probabilities)
    inside = probability > 0.5
    # Among the persons whose segmentation covers a pixel, the nearest skeleton; a pixel
    # covered by none of them is background.
    chosen = np.where(inside, distance, np.inf).argmin(axis=0)
    labels = np.where(inside.any(axis=0), chosen + 1, 0).astype(np.uint8)
    # Ids were decided at a quarter size; the outline comes from the full-size segmentations.
    full = cv2.resize(labels, (cols, rows), interpolation=cv2.INTER_NEAREST)
    union = np.max([person.probability for person in persons], axis=0) > 0.5
    return np.where(union, full, 0).astype(np.uint8)


def _number(labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Ids 1..n left to right by the persons' centres, small fragments dropped, at ``shape``."""
    import cv2

    present = [k for k in range(1, int(labels.max()) + 1) if (labels == k).mean() >= MIN_PERSON_SHARE]
    centres = {k: np.nonzero(labels == k)[1].mean() for k in present}
    numbered = np.zeros(labels.shape, np.uint8)
    for new, old in enumerate(sorted(present, key=centres.get), start=1):
        numbered[labels == old] = new
    rows, cols = shape
    if numbered.shape != (rows, cols):
        numbered = cv2.resize(numbered, (cols, rows), interpolation=cv2.INTER_NEAREST)
    return numbered


def _assemble(outlines: list[np.ndarray], shape: tuple[int, int]) -> np.ndarray:
    """Instance ids at ``shape`` from per-person probability maps: each pixel goes to the
    surest person above 0.5; ids are numbered left to right by the persons' centres."""
    rows, cols = shape
    if not outlines:
        return np.zeros(shape, np.uint8)
    stack = np.stack(outlines)
    best = stack.argmax(axis=0)
    labels = np.where(stack.max(axis=0) > 0.5, best + 1, 0)
    present = [k for k in range(1, len(outlines) + 1) if (labels == k).any()]
    centres = {k: np.argwhere(labels == k)[:, 1].mean() for k in present}
    order = {k: i + 1 for i, k in enumerate(sorted(present, key=centres.get))}
    relabelled = np.zeros(labels.shape, np.uint8)
    for old, new in order.items():
        relabelled[labels == old] = new
    if relabelled.shape != (rows, cols):
        import cv2

        relabelled = cv2.resize(relabelled, (cols, rows), interpolation=cv2.INTER_NEAREST)
    return relabelled

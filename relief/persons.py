"""Automatic person instance masks: every person in a photo, each with its own id.

:class:`PersonSegmenter` finds person candidates first (:mod:`relief.detectors`: faces,
windows, tiles, NanoDet's and HOG's bodies; a window or tile only where something hints at
a person) and gives each candidate's crop to the pose model with
segmentation; a candidate counts when at least two of its head and torso landmarks (nose,
shoulders, hips) fall on its segmentation, and a tile's candidate only when its outline
stays off the tile's inner edges (else it is part of someone larger). The same person
found twice (landmark boxes overlapping by half, or shared landmarks within a fifth of its
size) is kept once, and so is a body found twice on one outline; a pose fitted to a part
of someone larger (its landmarks or its outline on theirs) is not a person, nor is one that
neither a face on it nor a body detector's box (NanoDet's, HOG's) vouches for
(:func:`explained`). The union of the segmentations
is then split between the persons by nearest skeleton (their landmarks joined by
mediapipe's bones), which separates touching persons whose segmentations run into one
another. Persons no detector found get one more
chance: regions of mediapipe's selfie segmentation that no found person covers are
searched again by the pose model with the found persons painted out (a smaller pose found
there within a found person's reach is that person's missed part; a find needs a surer
NanoDet box than a candidate's, as the pose model fits bodies to what is left), and what it still
cannot place, if large and sure (a close-up seen from the side or the back, a body cut by
the frame), becomes a person of its own. So does a body NanoDet is sure of that no pose
explains (a person behind a railing, whom the pose model fits as a small whole body to the
part above it), segmented by the selfie segmentation on its own crop.

Measured in ``benchmarks/masks.py`` against the first method (now
``benchmarks/old_masks.py``), mediapipe's multi-person pose landmarker in place of the
pose model (``benchmarks/several_poses.py``: it found no more persons) and a person network
of our own that lost to the detectors (docs/benchmarks.md, docs/training.md).

A photo longer than ``MAX_ASPECT`` times its short side (a panorama of a group, a tall
strip) is searched in overlapping windows ``WINDOW_ASPECT`` short sides long
(:func:`windows`), each as a photo of its own, and their persons joined
(:func:`join_windows`): searched whole, a 6:1 panorama's persons were a sixth of the working
copy tall and none was found.

It returns an ``(H, W)`` uint8 instance mask: 0 background, k for person k, numbered left
to right (:func:`relief.labels.renumber`).
"""

from __future__ import annotations

import copy
import weakref
from dataclasses import dataclass

import numpy as np

from relief.core.outline import REFINE_RADIUS_SHARE, REFINE_SIDE, refine_instances
from relief.core.resample import detector_copy, detector_map
from relief.detectors import Detectors, body_box, clip_box
from relief.labels import ids_present, renumber

DETECTION_SIDE = 768  # photos are searched at about this long side
CROP_SIDE = 384  # each candidate crop is segmented at about this long side
MAX_PERSONS = 12
MIN_PERSON_SHARE = 0.0004  # outlines smaller than this share of the photo are dropped
KEY_LANDMARKS = (0, 11, 12, 23, 24)  # mediapipe pose: nose, shoulders, hips
MIN_CONFIDENCE = 0.7  # mean segmentation probability over a person's outline
SAME_PERSON_IOU = 0.5  # two landmark boxes overlapping this much are one person found twice
CLOSE_UP_SHARE = 0.03  # a selfie-segmentation region this large and this sure is a person
CLOSE_UP_CONFIDENCE = 0.8
CLOSE_UP_SCORE = 0.3  # ... and, without a face on it, a NanoDet person (a candidate) on its box (a facade is not)
SEARCH_REGIONS = 4  # unexplained segmentation regions searched again, largest first
SEARCH_BODIES = 6  # NanoDet boxes no found person fills, searched again, surest first
SEARCH_MIN_SHARE = 0.002
SEGMENTED_BODY_SCORE = 0.4  # a NanoDet person this sure that no pose explains is segmented on its own
SEGMENTED_BODY_IOU = 0.4  # ... and kept if its segmentation's box matches the detector's this much
SEGMENTED_BODY_HEIGHT = 0.1  # ... and is this share of the photo's long side tall (a sign on a post is not)
SEGMENTED_BODY_MARGIN = 0.1  # ... and holds only what lies within this share of the box's size around it
NESTED_SHARE = 0.9  # a body box this much inside another, ...
NESTED_WIDTH_IOU = 0.7  # ... their horizontal extents overlapping this much, boxes the same person
NEAR_SHARE = 0.02  # a region this share of the photo's long side from a found person is beside them
PART_SCALE = 3.0  # a person this many times smaller than one whose outline holds its landmarks is a part of it
PART_REACH_SCALE = 1.5  # a searched pose this much smaller than a found person, within its reach, is a part of it
TINY_PART_SCALE = 10.0  # a pose this many times smaller than a person whose outline holds half of its own is part of it
ON_BONES_SHARE = 0.04  # a pose whose landmarks lie this near another's bones (share of its spread) is on its body
SAME_OUTLINE_IOU = 0.7  # two finds on this much the same outline, one's landmarks inside the other's, are one body
REACH = 0.35  # a person's pixels lie within this share of its skeleton's spread from its bones
EXPLAINING_FACE_SHARE = 0.1  # a face this share of an outline's width, on it, vouches for it
EXPLAINING_BOX_IOU = 0.3  # a body detector's box overlapping an outline's box this much vouches for it
LYING_SHARE = 0.25  # a pose whose visible landmarks lie in a strip this share as tall as it is wide lies flat ...
LYING_TORSO_SLOPE = 0.5  # ... or its torso rises less than this share of its run across (27 degrees)
LYING_SCORE = 0.4  # ... and is vouched for only by a face or a NanoDet box this sure (a table top's edge lies flat too)
LYING_BOX_IOU = 0.5  # ... on its outline's box this much
SAME_BODY_BONES = 0.05  # two poses this near each other's bones, on each other's outlines, are one body
ACROSS_SHARE = 0.25  # a pose with this share of its landmarks on each of two others' outlines ...
ACROSS_TOGETHER = 0.75  # ... and this much on the two, its outline as much theirs, is fitted across them
SEARCH_VOUCHER_SCORE = 0.2  # a search's find needs a NanoDet box this sure on it (or a face, a HOG window)
WORTH_SELFIE_SHARE = 0.005  # a window or tile this much sure in the selfie segmentation is searched
OUTLINE_GROWTH = 0.02  # a found person's outline grown by this share of the long side explains the selfie's fringe
# A found person explains a body box when this share of the smaller of the box and its
# outline's box lies in the other (HOG's windows are padded: a pedestrian's IoU with its
# window is about a quarter).
HINT_OVERLAP = 0.5
GRID_SOURCES = ("window", "tile")  # the candidates searched after the others, where those left something
MAX_ASPECT = 2.0  # a photo longer than this many short sides is searched in windows
WINDOW_ASPECT = 2.0  # each window's long side, in the photo's short sides
WINDOW_STEP = 0.5  # windows start at most this share of a window's long side apart
MAX_WINDOWS = 8  # at most this many (longer windows past an 8:1 photo: a 1:1000 strip is not searched 1000 times)


@dataclass
class Person:
    """One person the pose model found: its visible landmarks (``(n, 2)`` x, y in pixels of
    the working copy, with their mediapipe indices) and its segmentation probability there."""

    points: np.ndarray
    indices: np.ndarray
    probability: np.ndarray  # (rows, cols) float32 of the working copy
    confidence: float
    # Every landmark the pose model placed, seen or not, in or out of the photo, (33, 2)
    # pixels: the whole skeleton, for how far the person may reach (a bust's hips are below
    # the frame, and its chest is between them and the shoulders).
    skeleton: np.ndarray | None = None

    def outline_box(self) -> tuple[int, int, int, int] | None:
        """The box ``(x0, y0, x1, y1)`` of its outline (probability over 0.5), pixels; None if empty."""
        outline = self.probability > 0.5
        # The rows and columns it reaches (a tenth of the time of its pixels' coordinates).
        rows, cols = np.flatnonzero(outline.any(axis=1)), np.flatnonzero(outline.any(axis=0))
        return (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1) if len(rows) else None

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

    def __init__(self, *, verbose: bool = False, detectors: Detectors | None = None):
        self._detectors = detectors or Detectors(verbose=verbose)
        # The photo last searched (a weak reference: a 12 MP photo is not kept alive for it)
        # and the face boxes found in it, in its pixels: :meth:`faces` of that same array
        # returns them instead of detecting them again.
        self._searched: tuple[weakref.ref, list] | None = None

    def instances(self, rgb: np.ndarray) -> np.ndarray:
        """``(H, W, 3)`` float RGB in [0, 1] -> ``(H, W)`` uint8 instance mask."""
        labels, probability = self.detect(rgb)
        numbered = renumber(labels, min_share=MIN_PERSON_SHARE)
        # Outlines on the photo's edges at full size, not the detectors' upsampled staircase;
        # a photo searched in windows refined as finely as one window would be.
        x0, y0, x1, y1 = windows(rgb.shape[:2])[0]
        per_window = max(rgb.shape[:2]) / max(x1 - x0, y1 - y0)  # 1 for a photo searched whole
        refined = refine_instances(rgb, numbered, probability, side=round(REFINE_SIDE * per_window),
                                   radius_share=REFINE_RADIUS_SHARE / per_window)
        return renumber(refined, min_share=MIN_PERSON_SHARE)

    def detect(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The detectors' persons on the working copy (long side ``DETECTION_SIDE``; a long
        photo's, searched in :func:`windows`, as large as each window's): instance ids
        ``(h, w)`` uint8 (not yet numbered or cleaned of fragments) and the person
        probability ``(h, w)`` float32 in [0, 1] they rest on."""
        boxes = windows(rgb.shape[:2])
        self._searched = None
        found = [self._detect_in(rgb[y0:y1, x0:x1]) for x0, y0, x1, y1 in boxes]
        self._searched = (weakref.ref(rgb), _photo_faces([faces for _, _, faces in found], boxes))
        if len(boxes) == 1:
            return found[0][:2]
        return join_windows([(labels, probability) for labels, probability, _ in found], boxes, rgb.shape[:2])

    def _detect_in(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[list, float]]:
        """:meth:`detect` on one photo or window, searched whole; also the face boxes found,
        with the working copy's scale: ``(boxes, factor)``."""
        work, factor = detector_copy(rgb, DETECTION_SIDE)
        persons: list[Person] = []
        bodies = self._detectors.body_boxes(work)
        candidates = self._detectors.candidates(work, bodies)
        faces = [candidate.face for candidate in candidates if candidate.face is not None]
        selfie = self._detectors.selfie(work)
        for found in self._search_candidates(work, candidates, bodies, faces, selfie):
            self._add(persons, found)
        from relief.person_detector import PERSON_SCORE

        sure = [box for box, score in bodies.get("nanodet", []) if score >= PERSON_SCORE]
        persons = _without_parts(persons, self._detectors.bones, sure)

        def vouched(person: Person) -> bool:
            return self._vouched(person, faces, bodies)

        persons = [person for person in persons if vouched(person)]
        rows, cols = work.shape[:2]
        bones = self._detectors.bones
        labels = _partition(persons, bones, (rows, cols))
        # Boxes of NanoDet's persons that no found person fills, then regions the selfie
        # segmentation marks that no found person covers: each searched again by the pose
        # model, with the found persons painted out (someone behind or beside a found person,
        # whom the pose model's own detector passes over for the more prominent one). What a
        # search finds needs a surer voucher: in a photo with the persons painted out the pose
        # model fits bodies to what is left, a facade behind a group, which NanoDet half-sees.
        searched_bodies = self._search_vouchers(bodies)

        def search_vouched(person: Person) -> bool:
            return self._vouched(person, faces, searched_bodies)

        for box in self._unfilled_bodies(bodies.get("nanodet", []), persons, (rows, cols))[:SEARCH_BODIES]:
            labels = self._search(work, box, persons, labels, bones, search_vouched)
        if selfie is not None:
            for box in _unexplained_boxes(selfie, labels)[:SEARCH_REGIONS]:
                labels = self._search(work, box, persons, labels, bones, search_vouched)
        probability = np.max([person.probability for person in persons], axis=0) if persons \
            else np.zeros((rows, cols), np.float32)
        segmented = self._segmented_bodies(work, bodies.get("nanodet", []), labels)
        probability = np.where(segmented > 0, segmented, probability)
        if selfie is not None:
            close_up = self._add_close_ups(selfie, labels, faces, bodies.get("nanodet", []),
                                           face_ok=lambda face: self._detectors.face_meshed(work, face))
            probability = np.where(close_up, selfie, probability)
        return labels, probability.astype(np.float32), (faces, factor)

    def _search_candidates(self, work: np.ndarray, candidates: list, bodies: dict, faces: list,
                           selfie: np.ndarray | None) -> list[Person]:
        """The persons the pose model finds in the candidates, in the order :meth:`_add`
        takes them. The candidates a detector or the face detector gave are searched first;
        then the windows and tiles worth it given what those found (:meth:`_worth_searching`
        of the hints they leave unexplained, :meth:`_hints`): on a photo of one or two
        persons every window and tile held only a person found already (13 pose calls for
        the example portrait's one person, 7 now). Each round's calls run in parallel, their
        finds in the candidates' order."""
        def search(chosen: list) -> list[Person]:
            return self._search_boxes(work, chosen)

        first = search([candidate for candidate in candidates if candidate.source not in GRID_SOURCES])
        found: list[Person] = []
        for person in first:
            self._add(found, person)
        found = [person for person in found if self._vouched(person, faces, bodies)]
        hints = self._hints(bodies, faces, found)
        if selfie is not None and found:
            selfie = np.where(_outlines(found, work.shape[:2]), 0.0, selfie)
        return first + search([candidate for candidate in candidates if candidate.source in GRID_SOURCES
                               and self._worth_searching(candidate, hints, selfie)])

    def _search_boxes(self, work: np.ndarray, chosen: list) -> list[Person]:
        """The persons :meth:`_whole_persons_in` each candidate's box, in the candidates'
        order, the pose calls in parallel. Candidates of one box (the whole photo, a face's
        grown box and NanoDet's box on a portrait) give the same finds: the pose model runs
        once per box (static image mode: the same crop, the same poses), and each candidate
        gets its own copies (the example portrait at 1024 px: 8 pose calls -> 6)."""
        boxes = list(dict.fromkeys(tuple(candidate.box) for candidate in chosen))
        finds = dict(zip(boxes, self._detectors.map(lambda box: self._whole_persons_in(work, box), boxes)))
        return [copy.copy(person) for candidate in chosen for person in finds[tuple(candidate.box)]]

    @staticmethod
    def _hints(bodies: dict, faces: list, found: list[Person] = ()) -> list[tuple[float, float, float, float]]:
        """The boxes ``(x0, y0, x1, y1)`` that hint at a person the ``found`` persons do not
        explain: a sure NanoDet person's (``PERSON_SCORE``), a HOG window's, a face's. Each
        found person explains at most one box of each detector, the one its outline's box
        matches best (by IoU, among those it overlaps by ``HINT_OVERLAP``, :func:`_overlap`;
        a face, one whose centre its outline holds): two pedestrians walking side by side
        give two NanoDet boxes, and the pose calls on both boxes' crops found only the more
        prominent of them (the video's frame 100; a tile found the other)."""
        from relief.person_detector import PERSON_SCORE

        boxes = [person.outline_box() for person in found]
        hints = []
        for name, detected in bodies.items():
            detected = [box for box, score in detected if name != "nanodet" or score >= PERSON_SCORE]
            pairs = sorted(((box_iou(hint, box), i, j) for i, hint in enumerate(detected)
                            for j, box in enumerate(boxes) if box is not None and _overlap(hint, box) >= HINT_OVERLAP),
                           reverse=True)
            hints += [detected[i] for i in _unmatched(pairs, len(detected))]
        pairs = []
        for i, (x0, y0, x1, y1) in enumerate(faces):
            x, y = (x0 + x1) / 2, (y0 + y1) / 2
            for j, person in enumerate(found):
                rows, cols = person.probability.shape
                if 0 <= x < cols and 0 <= y < rows and person.probability[int(y), int(x)] > 0.5:
                    pairs.append((1.0, i, j))
        return hints + [faces[i] for i in _unmatched(pairs, len(faces))]

    @staticmethod
    def _search_vouchers(bodies: dict) -> dict:
        """The body boxes that may vouch for a search's find (:meth:`_search`): NanoDet's over
        ``SEARCH_VOUCHER_SCORE``, HOG's all."""
        return {name: [(box, score) for box, score in found if name != "nanodet" or score >= SEARCH_VOUCHER_SCORE]
                for name, found in bodies.items()}

    @staticmethod
    def _worth_searching(candidate, hints: list, selfie: np.ndarray | None) -> bool:
        """Whether a candidate is worth a pose call: a window or a tile only where something
        hints at a person, one of the ``hints``' boxes' centre in it (:meth:`_hints`), or
        ``WORTH_SELFIE_SHARE`` of it sure in the selfie segmentation (``(h, w)`` probability,
        0 where a found person is); every other candidate always. A fifth of the window and
        tile calls went to sky, walls and floor, and on photos without people they found
        poses in lights and chimneys (``benchmarks/masks.py``, method ``all-tiles``)."""
        if candidate.source not in GRID_SOURCES:
            return True
        x0, y0, x1, y1 = candidate.box
        if any(x0 <= (bx0 + bx1) / 2 < x1 and y0 <= (by0 + by1) / 2 < y1 for bx0, by0, bx1, by1 in hints):
            return True
        return selfie is not None and bool((selfie[y0:y1, x0:x1] > 0.5).mean() >= WORTH_SELFIE_SHARE)

    def _vouched(self, person: Person, faces: list, bodies: dict) -> bool:
        """Whether a found person is a body a detector trained on real photos sees, or has a
        face on it (:func:`explained`; ``bodies``: :meth:`relief.detectors.Detectors.body_boxes`).
        A pose lying flat needs a face or a NanoDet box over ``LYING_SCORE`` closely on it
        (IoU ``LYING_BOX_IOU``): the pose model lays a body along a table top's long edge, or
        through a person standing behind the table, and NanoDet half-sees a person in the
        table and what lies on it. Without NanoDet nothing is checked (the first HOG-only
        method)."""
        if "nanodet" not in self._detectors.bodies:
            return True
        if self._lying(person):
            sure = [box for box, score in bodies.get("nanodet", []) if score >= LYING_SCORE]
            return explained(person, faces, sure, box_iou_at_least=LYING_BOX_IOU)
        return explained(person, faces, [box for found in bodies.values() for box, _ in found])

    @staticmethod
    def _lying(person: Person) -> bool:
        """Whether a pose lies flat: its visible landmarks within a strip less than
        ``LYING_SHARE`` as tall as it is wide (persons standing, sitting, bending or cut by
        the frame to the head and shoulders span about half as much height as width or more:
        0.47 at least, on the benchmarks' rendered and real-background sets), or its torso
        (from the visible hips' middle to the visible shoulders' middle) rising less than
        ``LYING_TORSO_SLOPE`` of its length across: the pose model lays a body along a table
        top in front of persons whose legs it hides, its arms raised out of the strip."""
        if np.ptp(person.points[:, 1]) < LYING_SHARE * np.ptp(person.points[:, 0]):
            return True
        shoulders = person.points[np.isin(person.indices, (11, 12))]
        hips = person.points[np.isin(person.indices, (23, 24))]
        if not len(shoulders) or not len(hips):
            return False
        dx, dy = shoulders.mean(axis=0) - hips.mean(axis=0)
        return bool(abs(dy) < LYING_TORSO_SLOPE * abs(dx))

    def _segmented_bodies(self, work: np.ndarray, bodies: list, labels: np.ndarray) -> np.ndarray:
        """Persons the pose model cannot place though a body detector is sure of them (a
        person behind a railing or a table, whose occluder leads the pose model to fit a
        small whole body to the part above it, or nothing): each NanoDet box over
        ``SEGMENTED_BODY_SCORE`` that no found person's outline explains
        (:meth:`_explained_bodies`) is segmented by the selfie segmentation on its crop (which
        follows a body through an occluder where the pose model gives up), and its largest
        sure region that no found person holds becomes a person of its own, in ``labels``,
        if it fills the box (its own box matches it by ``SEGMENTED_BODY_IOU``) and is not
        small (``SEGMENTED_BODY_HEIGHT``: the selfie segmentation, made for close-ups, takes a
        road sign on its post for a head on a body where NanoDet does). Returns the
        selfie probability ``(h, w)`` float32 where persons were added, 0 elsewhere."""
        import cv2
        from scipy.ndimage import find_objects

        rows, cols = labels.shape
        added = np.zeros(labels.shape, np.float32)
        boxes = [box for box, score in bodies if score >= SEGMENTED_BODY_SCORE]
        for index, box in enumerate(boxes):
            if labels.max() >= 255:
                break
            outlines = [(x.start, y.start, x.stop, y.stop) for y, x in filter(None, find_objects(labels))]
            if index in self._explained_bodies(boxes, outlines):
                continue
            x0, y0, x1, y1 = body_box(box, cols, rows)
            if min(x1 - x0, y1 - y0) < 16:
                continue
            probability = self._detectors.selfie(np.ascontiguousarray(work[y0:y1, x0:x1]))
            if probability is None:
                continue
            # Only near NanoDet's box: the crop's segmentation also takes in a second person
            # overlapping the first, whose own box NanoDet gives apart.
            bx0, by0, bx1, by1 = box
            margin = SEGMENTED_BODY_MARGIN * max(bx1 - bx0, by1 - by0)
            near = np.zeros(probability.shape, bool)
            nx0, ny0, nx1, ny1 = clip_box((bx0 - margin - x0, by0 - margin - y0, bx1 + margin - x0,
                                           by1 + margin - y0), x1 - x0, y1 - y0)
            near[ny0:ny1, nx0:nx1] = True
            sure = ((probability > 0.5) & near & (labels[y0:y1, x0:x1] == 0)).astype(np.uint8)
            count, regions, stats, _ = cv2.connectedComponentsWithStats(sure, connectivity=8)
            if count < 2:
                continue
            largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
            left, top, width, height = stats[largest, :4]
            own = (x0 + left, y0 + top, x0 + left + width, y0 + top + height)
            region = regions == largest
            if box_iou(box, own) < SEGMENTED_BODY_IOU or height < SEGMENTED_BODY_HEIGHT * max(rows, cols) \
                    or probability[region].mean() < CLOSE_UP_CONFIDENCE:
                continue
            labels[y0:y1, x0:x1][region] = labels.max() + 1
            added[y0:y1, x0:x1][region] = probability[region]
        return added

    @staticmethod
    def _add_close_ups(probability: np.ndarray, labels: np.ndarray, faces: list, bodies: list,
                       box_iou_at_least: float = EXPLAINING_BOX_IOU, face_ok=lambda face: True) -> np.ndarray:
        """Persons the pose model cannot place (close-ups seen from the side or the back,
        bodies cut by the frame): large, sure regions of the selfie segmentation that no
        found person covers become persons of their own, in place, if the face detector
        found a face in them that ``face_ok`` confirms (the face mesh places it: the face
        detector finds faces in an apple and in a logo, which the mesh does not), or if they
        stand apart from every found person (a region touching one without a face is a
        helmet, a bag or a chair beside them) and NanoDet finds a person on them
        (``bodies``: its ``(box, score)`` pairs; its box over ``CLOSE_UP_SCORE`` on the
        region's box, IoU ``box_iou_at_least``): the selfie segmentation alone marks a sunlit
        facade, a grapefruit or a baboon's face as sure as a person. Returns where they were
        added."""
        from scipy.ndimage import find_objects, label

        regions, _ = label((probability > 0.5) & (labels == 0))
        added = np.zeros(labels.shape, bool)
        next_id = int(labels.max()) + 1
        rows, cols = labels.shape
        centres = [(min(rows - 1, int((y0 + y1) / 2)), min(cols - 1, int((x0 + x1) / 2))) for x0, y0, x1, y1 in faces]
        # Near a found person, a region without a face is something of theirs or beside them.
        near_found = grown(labels > 0, max(2, round(NEAR_SHARE * max(rows, cols))))
        sure = [box for box, score in bodies if score >= CLOSE_UP_SCORE]
        for index, window in enumerate(find_objects(regions), start=1):
            if window is None:
                continue
            # Each region within its own box: a photo of many small regions does not cost
            # a pass over the whole frame for each.
            region = regions[window] == index
            rows_slice, cols_slice = window
            if np.count_nonzero(region) < CLOSE_UP_SHARE * regions.size or \
                    probability[window][region].mean() < CLOSE_UP_CONFIDENCE or next_id >= 255:
                continue
            box = (cols_slice.start, rows_slice.start, cols_slice.stop, rows_slice.stop)
            has_face = any(_in_window(region, window, (max(0, r), max(0, c))) and face_ok(face)
                           for (r, c), face in zip(centres, faces))
            if has_face or (not (region & near_found[window]).any()
                            and any(box_iou(box, body) >= box_iou_at_least for body in sure)):
                labels[window][region] = next_id
                added[window] |= region
                next_id += 1
        return added

    def faces(self, rgb: np.ndarray) -> list[tuple[float, float, float, float]]:
        """The face detector's boxes ``(x0, y0, x1, y1)`` in the photo's pixels
        (``(H, W, 3)`` float RGB in [0, 1]); a long photo's searched in :func:`windows`, a
        face found in two of them kept once. Those of the photo last searched for persons
        (the same array) are the faces that search found, not detected again."""
        if self._searched is not None and self._searched[0]() is rgb:
            return list(self._searched[1])
        boxes = windows(rgb.shape[:2])
        found = []
        for x0, y0, x1, y1 in boxes:
            work, factor = detector_copy(rgb[y0:y1, x0:x1], DETECTION_SIDE)
            found.append((self._detectors.faces(work), factor))
        return _photo_faces(found, boxes)

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, int]:
        """The binary mask of all persons and their count (for callers that want no ids)."""
        labels = self.instances(rgb)
        return labels > 0, int(labels.max())

    def _whole_persons_in(self, work: np.ndarray, box) -> list[Person]:
        """The persons in ``box``, whole: those whose outline reaches an edge of the box
        inside the photo are looked for again in a box grown by half on each side, and
        refused if they still reach one (a part of someone larger, cut by the box into a
        tile-edge rectangle; the other candidates find that person whole)."""
        found, cut = self._persons_in(work, box, whole=True)
        if not cut:
            return found
        x0, y0, x1, y1 = box
        rows, cols = work.shape[:2]
        grown = clip_box((x0 - 0.5 * (x1 - x0), y0 - 0.5 * (y1 - y0), x1 + 0.5 * (x1 - x0), y1 + 0.5 * (y1 - y0)),
                         cols, rows)
        if grown != tuple(box):
            found += self._persons_in(work, grown, whole=True)[0]
        return found

    def _persons_in(self, work: np.ndarray, box, free: np.ndarray | None = None,
                    whole: bool = False) -> tuple[list[Person], bool]:
        """The persons the pose model finds in ``box`` of the working copy, and whether any
        was refused for reaching an edge of the box inside the photo (only with ``whole``).
        ``free``: where persons may be, ``(h, w)`` bool of the working copy."""
        x0, y0, x1, y1 = box
        crop = work[y0:y1, x0:x1]
        if min(crop.shape[:2]) < 16:
            return [], False
        crop_scaled, _ = detector_copy(crop.astype(np.float32) / 255.0, CROP_SIDE)
        rows, cols = crop.shape[:2]
        persons, cut = [], False
        for pose in self._detectors.poses(crop_scaled):
            probability = detector_map(pose.segmentation, (cols, rows))
            if free is not None:
                probability = np.where(free[y0:y1, x0:x1], probability, 0.0)
            if whole and _reaches_inner_edge(probability > 0.5, box, work.shape[:2]):
                cut = True
                continue
            person = _person(pose, probability, box, work.shape[:2], crop_scaled.shape[:2])
            if person is not None:
                persons.append(person)
        return persons, cut

    def _search(self, work: np.ndarray, box, persons: list[Person], labels: np.ndarray, bones,
                vouched=lambda person: True) -> np.ndarray:
        """Persons the pose model finds in ``box`` with the found ones (``labels``) painted
        out, added to ``persons`` if ``vouched`` for, as every other find is (a pose fitted
        to a table top or a wall beside the painted-out persons has no face or body box on
        it); the labels partitioned again if any was."""
        found = labels > 0
        before = len(persons)
        with self._detectors.quiet():
            searched = self._persons_in(paint_out(work, found), box, free=~found)[0]
        for person in searched:
            # A smaller pose whose landmarks lie within a found person's reach is that
            # person's missed part (a patterned shirt its segmentation left out); one as
            # large is someone beside or behind them.
            if vouched(person) and not any(_spread(known) >= PART_REACH_SCALE * _spread(person) and
                                           _within_reach(person, known, bones) for known in persons):
                self._add(persons, person)
        return _partition(persons, bones, labels.shape) if len(persons) > before else labels

    @classmethod
    def _unfilled_bodies(cls, bodies: list, persons: list[Person], shape: tuple[int, int]) -> list[tuple]:
        """NanoDet's candidate boxes (over ``PERSON_SCORE``) that no found person's outline
        box fills, grown as candidates are, surest first. Each outline fills one box at most,
        the one it matches best (:meth:`_filled`): in a crowd the outline of a woman sitting
        beside someone standing overlapped his box by 0.31 as well as her own, and he was
        never searched."""
        from relief.person_detector import PERSON_SCORE

        outlines = [box for box in (person.outline_box() for person in persons) if box is not None]
        sure = [box for box, score in bodies if score > PERSON_SCORE]
        filled = cls._filled(sure, outlines)
        return [body_box(box, shape[1], shape[0]) for index, box in enumerate(sure) if index not in filled]

    @staticmethod
    def _filled(boxes: list, outlines: list) -> set[int]:
        """The indices of the body ``boxes`` that found persons' ``outlines`` fill, one box
        per outline at most (:func:`match_boxes`, IoU ``EXPLAINING_BOX_IOU``)."""
        return match_boxes(boxes, outlines, EXPLAINING_BOX_IOU)

    @classmethod
    def _explained_bodies(cls, boxes: list, outlines: list) -> set[int]:
        """The indices of the body ``boxes`` that found persons' ``outlines`` explain: those
        they fill (:meth:`_filled`, one box per outline), and a box of the same body as a
        filled one (:func:`_one_body_boxed_twice`): NanoDet boxes one person twice, whole
        and above a table in front, and the second box, segmented on its own, made the table
        a person."""
        filled = cls._filled(boxes, outlines)
        return filled | {index for index, box in enumerate(boxes)
                         if any(_one_body_boxed_twice(box, boxes[other]) for other in filled)}

    @staticmethod
    def _add(persons: list[Person], person: Person | None) -> None:
        """Add a person, or keep the surer of two finds of the same person (:meth:`Person.same_as`)."""
        if person is None:
            return
        for index, known in enumerate(persons):
            if known.same_as(person):
                if person.confidence > known.confidence:
                    persons[index] = Person(person.points, person.indices,
                                            np.maximum(known.probability, person.probability), person.confidence,
                                            person.skeleton)
                else:
                    known.probability = np.maximum(known.probability, person.probability)
                return
        if len(persons) < MAX_PERSONS:
            persons.append(person)


def _photo_faces(found: list[tuple[list, float]], boxes: list[tuple[int, int, int, int]]
                 ) -> list[tuple[float, float, float, float]]:
    """The face boxes of each window's working copy (``(boxes, factor)`` per window of
    ``boxes``) in the photo's pixels, a face found in two windows kept once."""
    faces: list[tuple[float, float, float, float]] = []
    for (found_here, factor), (x0, y0, _, _) in zip(found, boxes):
        for box in found_here:
            box = (box[0] / factor + x0, box[1] / factor + y0, box[2] / factor + x0, box[3] / factor + y0)
            if not any(box_iou(box, known) >= 0.5 for known in faces):
                faces.append(box)
    return faces


def windows(shape: tuple[int, int]) -> list[tuple[int, int, int, int]]:
    """Where a photo of ``shape`` (rows, columns) is searched, boxes ``(x0, y0, x1, y1)``:
    the whole photo, or where its long side is over ``MAX_ASPECT`` short sides, windows
    ``WINDOW_ASPECT`` short sides long along it (longer where more than ``MAX_WINDOWS``
    would be needed), evenly spaced from one end to the other and at most ``WINDOW_STEP``
    of a window apart (so a person up to half a window wide is whole in one of them). A
    window is as long as the longest photo searched whole: a 4:1 panorama of four persons
    searched whole gave two of them, in 2:1 windows all four (``benchmarks/wide_photos.py``).

    >>> windows((100, 150))
    [(0, 0, 150, 100)]
    >>> windows((100, 450))
    [(0, 0, 200, 100), (83, 0, 283, 100), (167, 0, 367, 100), (250, 0, 450, 100)]
    """
    rows, cols = shape
    short, long = min(rows, cols), max(rows, cols)
    if long <= MAX_ASPECT * short:
        return [(0, 0, cols, rows)]
    length = max(round(WINDOW_ASPECT * short), int(np.ceil(long / (1 + (MAX_WINDOWS - 1) * WINDOW_STEP))))
    count = int(np.ceil((long - length) / (WINDOW_STEP * length))) + 1
    starts = np.rint(np.linspace(0, long - length, count)).astype(int)
    if cols >= rows:
        return [(int(start), 0, int(start) + length, rows) for start in starts]
    return [(0, int(start), cols, int(start) + length) for start in starts]


def join_windows(found: list[tuple[np.ndarray, np.ndarray]], boxes: list[tuple[int, int, int, int]],
                 shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The persons of overlapping windows as one photo's: ``found`` holds each window's
    ids and probability (:meth:`PersonSegmenter.detect` on it, at its working size, the
    same for every window), ``boxes`` the windows in the photo's pixels, ``shape`` the
    photo's (rows, columns).

    Each person goes in once: those whole in their window (off its edges inside the photo)
    first, largest first, then those the window cut; one whose pixels lie mostly (half) on a
    person already in is that person seen again, and is left out. Returns ids ``(h, w)``
    uint8 and the probability (the windows' maximum) at the windows' working scale.
    """
    rows, cols = shape
    x0, y0, x1, y1 = boxes[0]
    factor = found[0][0].shape[1] / (x1 - x0)
    size = (max(1, round(rows * factor)), max(1, round(cols * factor)))
    labels = np.zeros(size, np.uint8)
    probability = np.zeros(size, np.float32)
    pieces = []
    for (ids, prob), (x0, y0, x1, y1) in zip(found, boxes):
        top, left = round(y0 * factor), round(x0 * factor)
        h, w = min(ids.shape[0], size[0] - top), min(ids.shape[1], size[1] - left)
        place = np.s_[top:top + h, left:left + w]
        np.maximum(probability[place], prob[:h, :w], out=probability[place])
        box = (left, top, left + w, top + h)
        for k in ids_present(ids[:h, :w]):  # a window the person fills has no 0 to drop
            piece = ids[:h, :w] == k
            cut = _reaches_inner_edge(piece, box, size)
            pieces.append((cut, -int(piece.sum()), place, piece))
    pieces.sort(key=lambda item: item[:2])
    next_id = 1
    for _, _, place, piece in pieces:
        region = labels[place]
        if (region[piece] > 0).mean() >= 0.5 or next_id > 255:
            continue
        region[piece & (region == 0)] = next_id
        next_id += 1
    return labels, probability


def _person(pose, probability: np.ndarray, box, shape: tuple[int, int], scaled: tuple[int, int]) -> Person | None:
    """A pose found in ``box``'s crop (scaled to ``scaled`` rows, cols) as a :class:`Person`
    of the working copy (``shape``), with its segmentation ``probability`` at the crop's
    size; None unless it is a real person: two of its head and torso landmarks (nose,
    shoulders, hips) seen and on its outline, and its outline sure."""
    x0, y0, _, _ = box
    rows, cols = probability.shape
    factor = np.array([cols / scaled[1], rows / scaled[0]])
    skeleton = pose.landmarks[:, :2] * factor
    seen = (pose.landmarks[:, 2] >= 0.5) & (skeleton[:, 0] >= 0) & (skeleton[:, 0] < cols) & \
        (skeleton[:, 1] >= 0) & (skeleton[:, 1] < rows)
    indices = np.flatnonzero(seen)
    on = probability[skeleton[indices, 1].astype(int), skeleton[indices, 0].astype(int)] > 0.5
    indices = indices[on]
    if np.isin(indices, KEY_LANDMARKS).sum() < 2:
        return None
    confidence = float(probability[probability > 0.5].mean())
    if confidence < MIN_CONFIDENCE:
        return None
    full = np.zeros(shape, np.float32)
    full[y0:y0 + rows, x0:x0 + cols] = probability
    offset = np.array([x0, y0])
    return Person(skeleton[indices] + offset, indices, full, confidence, skeleton + offset)


def _unmatched(pairs: list[tuple[float, int, int]], count: int) -> list[int]:
    """The indices ``i < count`` left unmatched when ``pairs`` ``(score, i, j)``, best first,
    match each ``i`` to one ``j`` and each ``j`` to one ``i`` greedily.

    >>> _unmatched([(0.9, 0, 0), (0.8, 1, 0), (0.2, 2, 1)], 4)
    [1, 3]
    """
    taken_i, taken_j = set(), set()
    for _, i, j in pairs:
        if i not in taken_i and j not in taken_j:
            taken_i.add(i)
            taken_j.add(j)
    return [i for i in range(count) if i not in taken_i]


def _overlap(a, b) -> float:
    """The share of the smaller of boxes ``a`` and ``b`` (``(x0, y0, x1, y1)``) that lies in the other.

    >>> _overlap((0, 0, 10, 10), (5, 0, 100, 100))
    0.5
    """
    inter = max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    smaller = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    return float(inter / smaller) if smaller > 0 else 0.0


def _outlines(persons: list[Person], shape: tuple[int, int]) -> np.ndarray:
    """Where the persons' outlines (probability over 0.5) lie, grown by ``OUTLINE_GROWTH``
    of the photo's long side (a selfie segmentation's fringe around a found person is not
    someone else): ``(h, w)`` bool of a ``shape`` (rows, columns) photo."""
    outlines = np.zeros(shape, bool)
    for person in persons:
        outlines |= person.probability > 0.5
    return grown(outlines, max(1, round(OUTLINE_GROWTH * max(shape)))) if outlines.any() else outlines


def _in_window(region: np.ndarray, window: tuple[slice, slice], point: tuple[int, int]) -> bool:
    """Whether the frame's pixel ``point`` (row, column) is in ``region``, a bool mask of the
    frame's ``window`` (its rows' and columns' slices).

    >>> region = np.array([[False, True], [True, True]])
    >>> window = (slice(10, 12), slice(20, 22))
    >>> _in_window(region, window, (10, 21)), _in_window(region, window, (10, 20)), _in_window(region, window, (0, 0))
    (True, False, False)
    """
    (rows, cols), (r, c) = window, point
    return bool(rows.start <= r < rows.stop and cols.start <= c < cols.stop and region[r - rows.start, c - cols.start])


def _reaches_inner_edge(outline: np.ndarray, box, shape: tuple[int, int], margin: int = 2) -> bool:
    """Whether a crop's ``outline`` touches an edge of its ``box`` that is not the photo's."""
    x0, y0, x1, y1 = box
    rows, cols = shape
    return bool((x0 > 0 and outline[:, :margin].any()) or (y0 > 0 and outline[:margin].any())
                or (x1 < cols and outline[:, -margin:].any()) or (y1 < rows and outline[-margin:].any()))


def paint_out(work: np.ndarray, found: np.ndarray) -> np.ndarray:
    """A copy of the photo with the found persons (and a margin) filled with the background's
    median colour, so that the pose model looks for someone else."""
    if not found.any():
        return work
    background = ~grown(found, 2)
    fill = median_colour(work[background]) if background.any() else np.array([127, 127, 127])
    import cv2

    # OpenCV's masked copy of a plain fill: a tenth of the time of numpy's indexing by the mask.
    return cv2.copyTo(np.full_like(work, fill.astype(np.uint8)), grown(found, 6).view(np.uint8), work.copy())


def grown(mask: np.ndarray, steps: int) -> np.ndarray:
    """``(H, W)`` bool ``mask`` grown by ``steps`` pixels in the city-block metric: scipy's
    ``binary_dilation(mask, iterations=steps)`` (its cross, repeated), as one OpenCV dilation
    by the diamond those steps make, five times faster.

    >>> corner = np.zeros((3, 3), bool); corner[0, 0] = True
    >>> grown(corner, 1).astype(int).tolist()
    [[1, 1, 0], [1, 0, 0], [0, 0, 0]]
    """
    import cv2

    rows, cols = np.mgrid[-steps:steps + 1, -steps:steps + 1]
    diamond = (np.abs(rows) + np.abs(cols) <= steps).astype(np.uint8)
    return cv2.dilate(np.asarray(mask, np.uint8), diamond).astype(bool)


def median_colour(pixels: np.ndarray) -> np.ndarray:
    """``np.median(pixels, axis=0)`` of ``(n, 3)`` uint8 pixels, from each channel's histogram
    (a sort of n values per channel, 35 ms for a 768 px photo's background, was the search's
    costliest step). Float64; the mean of the two middle values when n is even.

    >>> median_colour(np.array([[1, 9, 0], [3, 2, 0], [8, 2, 255], [4, 7, 255]], np.uint8)).tolist()
    [3.5, 4.5, 127.5]
    """
    n = len(pixels)
    out = np.empty(pixels.shape[1])
    for channel in range(pixels.shape[1]):
        cumulative = np.cumsum(np.bincount(pixels[:, channel], minlength=256))
        low = int(np.searchsorted(cumulative, (n - 1) // 2, side="right"))  # the value at sorted index (n-1)//2
        high = int(np.searchsorted(cumulative, n // 2, side="right"))
        out[channel] = (low + high) / 2
    return out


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
        boxes.append(
            (size, clip_box((x.start - 0.4 * w, y.start - 0.2 * h, x.stop + 0.4 * w, y.stop + 0.2 * h), cols, rows))
        )
    return [box for _, box in sorted(boxes, reverse=True)]


def explained(person: Person, faces: list, bodies: list, box_iou_at_least: float = EXPLAINING_BOX_IOU) -> bool:
    """Whether a found person is vouched for: a face box's centre on its outline, the face at
    least ``EXPLAINING_FACE_SHARE`` of the outline's width, or a body detector's box
    (``bodies``: NanoDet's persons, HOG's windows; pixel boxes ``(x0, y0, x1, y1)`` of the
    working copy) on its outline's box (IoU ``box_iou_at_least``). A pose fitted to a
    table top, a row of lights or a wall has neither."""
    outline = person.outline_box()
    if outline is None:
        return False
    for x0, y0, x1, y1 in faces:
        cx, cy = int((x0 + x1) / 2), int((y0 + y1) / 2)
        if outline[0] <= cx < outline[2] and outline[1] <= cy < outline[3] and person.probability[cy, cx] > 0.5 \
                and x1 - x0 >= EXPLAINING_FACE_SHARE * (outline[2] - outline[0]):
            return True
    return any(box_iou(outline, box) >= box_iou_at_least for box in bodies)


def box_iou(a, b) -> float:
    """Intersection over union of two ``(x0, y0, x1, y1)`` boxes."""
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - w * h
    return float(w * h / union) if union > 0 else 0.0


def _one_body_boxed_twice(a, b) -> bool:
    """Whether two ``(x0, y0, x1, y1)`` body boxes are one person's, whole and cut short: the
    smaller lies ``NESTED_SHARE`` inside the other and their columns match (IoU of their
    horizontal extents ``NESTED_WIDTH_IOU``). Someone behind a person, whose box lies in
    theirs too, stands to one side of them or is narrower.

    >>> _one_body_boxed_twice((0, 0, 10, 20), (0, 0, 10, 9)), _one_body_boxed_twice((0, 0, 10, 20), (5, 2, 9, 10))
    (True, False)
    """
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    smaller = min((a[2] - a[0]) * (a[3] - a[1]), (b[2] - b[0]) * (b[3] - b[1]))
    columns = max(a[2], b[2]) - min(a[0], b[0])
    return bool(smaller > 0 and w * h >= NESTED_SHARE * smaller and w >= NESTED_WIDTH_IOU * columns)


def match_boxes(boxes: list, others: list, iou_at_least: float) -> set[int]:
    """The indices of ``boxes`` matched one to one to ``others`` (both ``(x0, y0, x1, y1)``),
    greedily by IoU, best pairs first, each pair overlapping by ``iou_at_least``.

    >>> sorted(match_boxes([(0, 0, 10, 10), (6, 0, 16, 10)], [(1, 0, 11, 10)], 0.3))
    [0]
    """
    pairs = sorted(((box_iou(box, other), i, j) for i, box in enumerate(boxes) for j, other in enumerate(others)),
                   reverse=True)
    matched, taken = set(), set()
    for iou, i, j in pairs:
        if iou < iou_at_least:
            break
        if i not in matched and j not in taken:
            matched.add(i)
            taken.add(j)
    return matched


def _without_parts(persons: list[Person], bones=(), boxes=()) -> list[Person]:
    """The persons without those that are a part of another or the same body found twice
    (:func:`_part_of`; ``bones``: the pose model's landmark pairs, ``boxes``: a person
    detector's sure boxes ``(x0, y0, x1, y1)``), and without poses fitted across two of the
    others (:func:`_across_two`)."""
    # A pair apart (outline boxes disjoint, no landmark of either in the other's outline box)
    # meets none of _part_of's tests, each of which needs landmarks on the other's outline
    # or the outlines to overlap: skipping it spares full-photo masks for every pair (a
    # street of a dozen pedestrians is 132 pairs).
    outline_boxes = {id(person): person.outline_box() for person in persons}

    def near(person: Person, other: Person) -> bool:
        a, b = outline_boxes[id(person)], outline_boxes[id(other)]
        if b is None:
            return False
        if a is not None and a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
            return True
        return _any_inside(person.points, b, person.probability.shape) or \
            (a is not None and _any_inside(other.points, a, other.probability.shape))

    kept = [person for person in persons if not any(other is not person and near(person, other)
                                                    and _part_of(person, other, bones, boxes) for other in persons)]
    return [person for person in kept if not _across_two(person, [other for other in kept if other is not person])]


def _any_inside(points: np.ndarray, box, shape: tuple[int, int]) -> bool:
    """Whether any of ``points`` (``(n, 2)`` x, y) lies in ``box`` (x0, y0, x1, y1), read as
    :func:`_part_of` reads them: whole pixels, clipped to a ``shape`` (rows, columns) photo.

    >>> _any_inside(np.array([[-5.0, 3.0]]), (0, 0, 2, 5), (10, 10))    # clipped to column 0
    True
    """
    x = np.clip(points[:, 0].astype(int), 0, shape[1] - 1)
    y = np.clip(points[:, 1].astype(int), 0, shape[0] - 1)
    return bool(((x >= box[0]) & (x < box[2]) & (y >= box[1]) & (y < box[3])).any())


def _across_two(person: Person, others: list[Person]) -> bool:
    """Whether ``person`` is one pose fitted across two other persons side by side (the pose
    model, given a crop of two pedestrians, can place one shoulder on each): its visible
    landmarks lie on the outlines of two others, each holding at least
    ``ACROSS_SHARE`` of them and the two together ``ACROSS_TOGETHER`` (a landmark on both
    counts for neither), and its own outline is, as much, theirs. Its segmentation then
    takes in both, and the split by nearest skeleton cut them into a patchwork of ids."""
    own = person.probability > 0.5
    area = int(own.sum())
    if len(others) < 2 or not area:
        return False
    rows, cols = own.shape
    x = np.clip(person.points[:, 0].astype(int), 0, cols - 1)
    y = np.clip(person.points[:, 1].astype(int), 0, rows - 1)
    holds = np.stack([other.probability[y, x] > 0.5 for other in others])  # (others, landmarks)
    alone = holds & (holds.sum(axis=0) == 1)
    shares = alone.mean(axis=1)
    first, second = np.argsort(shares)[::-1][:2]
    if shares[second] < ACROSS_SHARE or shares[first] + shares[second] < ACROSS_TOGETHER:
        return False
    covered = (others[first].probability > 0.5) | (others[second].probability > 0.5)
    return bool((own & covered).sum() >= ACROSS_TOGETHER * area)


def _part_of(person: Person, other: Person, bones=(), boxes=()) -> bool:
    """Whether ``person`` is a part of ``other`` or ``other`` found again:

    - its visible landmarks lie, most of them, on the outline of a person ``PART_SCALE``
      times its size (a tile's crop of a face or a hand, taken by the pose model for a small
      whole person);
    - its outline lies, most of it, inside an outline ``PART_SCALE`` squared times its area
      (a second pose the landmarker fits to someone's legs or arms);
    - its outline lies, half of it, inside the outline of a person ``TINY_PART_SCALE`` times
      its size: a whole skeleton the pose model squeezed into a portrait's hair beside the
      ear (the example portrait at 3000x4000 px: 75 px against 1714, its outline 68% inside
      the portrait's and 24% of its landmarks), where no one stands a tenth of another's size;
    - its outline is nearly ``other``'s and its visible landmarks lie inside ``other``'s,
      who has more of them (one body taken for two overlapping persons; a person hidden
      behind it but for an arm goes with it, which is the lesser harm: the body stays whole);
    - its landmarks lie on ``other``'s bones (their median distance under ``ON_BONES_SHARE``
      of ``other``'s spread), all of them on ``other``'s outline and its outline inside
      ``other``'s, who has more landmarks seen: the same body refitted in a smaller crop,
      skewed, which the landmark boxes do not match (a woman found whole and again as two
      narrower poses on her torso and her side), unless one of ``boxes`` is its own (it
      matches its outline's box, by IoU ``EXPLAINING_BOX_IOU``, better than ``other``'s):
      a child in front of an adult's legs, whom the adult's segmentation takes in, lies on
      the adult's bones too;
    - it and ``other``, who has more landmarks seen, are one body fitted twice
      (:func:`_same_body_twice`).
    """
    own, theirs = person.probability > 0.5, other.probability > 0.5
    rows, cols = own.shape
    x = np.clip(person.points[:, 0].astype(int), 0, cols - 1)
    y = np.clip(person.points[:, 1].astype(int), 0, rows - 1)
    if _spread(other) >= PART_SCALE * _spread(person) and theirs[y, x].mean() >= 0.6:
        return True
    area, overlap = int(own.sum()), int((own & theirs).sum())
    if area and theirs.sum() >= PART_SCALE ** 2 * area and overlap >= 0.8 * area:
        return True
    if area and _spread(other) >= TINY_PART_SCALE * _spread(person) and overlap >= 0.5 * area:
        return True
    (ax0, ay0), (ax1, ay1) = person.points.min(axis=0), person.points.max(axis=0)
    (bx0, by0), (bx1, by1) = other.points.min(axis=0), other.points.max(axis=0)
    inside = max(0.0, min(ax1, bx1) - max(ax0, bx0)) * max(0.0, min(ay1, by1) - max(ay0, by0))
    union = area + int(theirs.sum()) - overlap
    more = (len(other.indices), other.confidence) > (len(person.indices), person.confidence)
    if more and union and overlap >= SAME_OUTLINE_IOU * union and inside >= 0.8 * max((ax1 - ax0) * (ay1 - ay0), 1.0):
        return True
    if more and len(bones) and _same_body_twice(person, other, bones):
        return True
    if not (more and len(bones) and other.skeleton is not None and area and overlap >= 0.9 * area
            and theirs[y, x].mean() >= 0.9
            and np.median(_bone_distances(person.points, other.skeleton, bones)) <= ON_BONES_SHARE * _spread(other)):
        return False
    own_box, their_box = person.outline_box(), other.outline_box()
    return not any(box_iou(box, own_box) >= EXPLAINING_BOX_IOU and box_iou(box, own_box) > box_iou(box, their_box)
                   for box in boxes)


def _same_body_twice(person: Person, other: Person, bones) -> bool:
    """Whether two poses are one body fitted twice, one outline taking in more around it
    (a bag, a post beside it), so that neither outline is nearly the other's: each one's
    visible landmarks lie on the other's outline (90%) and on the other's bones (their
    median distance within ``SAME_BODY_BONES`` of the other's spread). A child in front of
    an adult lies on the adult's bones, but the adult's head and shoulders are not on the
    child's outline."""
    for a, b in ((person, other), (other, person)):
        if b.skeleton is None:
            return False
        theirs = b.probability > 0.5
        rows, cols = theirs.shape
        x = np.clip(a.points[:, 0].astype(int), 0, cols - 1)
        y = np.clip(a.points[:, 1].astype(int), 0, rows - 1)
        if theirs[y, x].mean() < 0.9 or \
                np.median(_bone_distances(a.points, b.skeleton, bones)) > SAME_BODY_BONES * _spread(b):
            return False
    return True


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
    def bone_distance(lookup: dict) -> np.ndarray:
        skeleton = np.full((small[1], small[0]), 255, np.uint8)
        for a, b in bones:
            if a in lookup and b in lookup:
                cv2.line(skeleton, tuple(int(v) for v in lookup[a]), tuple(int(v) for v in lookup[b]), 0, 1)
        for point in lookup.values():
            cv2.circle(skeleton, tuple(int(v) for v in point), 1, 0, -1)
        return cv2.distanceTransform(skeleton, cv2.DIST_L2, 3)

    distances, reaches, probabilities = [], [], []
    for person in persons:
        visible = bone_distance(dict(zip(person.indices.tolist(), person.points / step)))
        distances.append(visible)
        # A person reaches only so far from its whole skeleton (hair, a coat, a bag in the
        # hand; the legs under a long dress, whose landmarks the pose model places but does
        # not see): a table, a crowd or a wall its segmentation runs into beyond is not it.
        whole = visible if person.skeleton is None else bone_distance(dict(enumerate(person.skeleton / step)))
        reaches.append(whole <= REACH * _spread(person) / step)
        probabilities.append(cv2.resize(person.probability, small, interpolation=cv2.INTER_AREA))
    distance, probability = np.stack(distances), np.stack(probabilities)
    inside = (probability > 0.5) & np.stack(reaches)
    # Among the persons whose segmentation covers a pixel, the nearest skeleton; a pixel
    # covered by none of them is background.
    chosen = np.where(inside, distance, np.inf).argmin(axis=0)
    labels = np.where(inside.any(axis=0), chosen + 1, 0).astype(np.uint8)
    # Ids were decided at a quarter size; the outline comes from the full-size segmentations.
    full = detector_map(labels, (cols, rows), nearest=True)
    union = np.max([person.probability for person in persons], axis=0) > 0.5
    return np.where(union, full, 0).astype(np.uint8)


def _within_reach(person: Person, other: Person, bones) -> bool:
    """Whether most (60%) of ``person``'s visible landmarks lie within ``other``'s reach
    (``REACH`` times its spread) of ``other``'s whole skeleton's bones."""
    if other.skeleton is None:
        return False
    return bool((_bone_distances(person.points, other.skeleton, bones) <= REACH * _spread(other)).mean() >= 0.6)


def _bone_distances(points: np.ndarray, skeleton: np.ndarray, bones) -> np.ndarray:
    """``(n,)`` each of ``points`` ``(n, 2)``'s distance to the nearest of ``bones`` (index
    pairs) of ``skeleton`` ``(33, 2)``, pixels."""
    a = skeleton[[i for i, _ in bones]]
    b = skeleton[[j for _, j in bones]]
    along = b - a  # (bones, 2)
    offset = points[:, None, :] - a[None]  # (points, bones, 2)
    t = np.clip((offset * along).sum(-1) / np.maximum((along ** 2).sum(-1), 1e-9), 0.0, 1.0)
    return np.linalg.norm(offset - t[..., None] * along, axis=-1).min(axis=1)


def _spread(person: Person) -> float:
    """A person's size for its reach: the spread of its whole skeleton (every landmark the
    pose model placed, in or out of the photo; a bust's hips lie below the frame), pixels.
    (Its torso's length was tried and cut off legs under a long dress, whose landmarks the
    pose model does not see.)"""
    points = person.skeleton if person.skeleton is not None else person.points
    return float(max(np.ptp(points[:, 0]), np.ptp(points[:, 1]), 4.0))

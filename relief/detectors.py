"""The offline person detectors and where they look: mediapipe 0.10.21, NanoDet and OpenCV's HOG.

:class:`Detectors` loads mediapipe's pose model (landmarks and a person segmentation for
one person per call), its full-range face detector (many faces, small ones too), its
selfie segmentation, NanoDet's COCO persons (:mod:`relief.person_detector`) and OpenCV's
HOG people detector (weights built into OpenCV), once.
:meth:`Detectors.candidates` lists the regions of a photo worth giving to the pose model:
the whole photo, a body's box below each face, three overlapping vertical windows (groups
stand side by side; each window yields its most prominent person), a 3x2 grid of
overlapping tiles (a person a tenth of the photo tall is too small for the pose model's
own detector in the whole photo or a window), NanoDet's persons and HOG's upright bodies.

How the candidates become persons is :mod:`relief.persons`'.
"""

from __future__ import annotations

import os
import queue
import weakref
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from relief.core.resample import detector_copy
from relief.logs import third_party_quiet

# HOG runs on a copy of this long side: its window is 128 pixels tall, so at 960 it finds
# persons from about an eighth of the photo's height up (at 480, a quarter; measured on
# OpenCV's pedestrian video: 5 of 8 pedestrians against none, 0.15 s against 0.06 s).
HOG_SIDE = 960
# The step between HOG's pyramid levels. 1.1 takes about half the time of 1.05 (0.10
# against 0.18 s on the video's frames). Alone it missed a pedestrian in the video's frame
# 700; beside NanoDet's boxes it finds every person 1.05 finds (docs/benchmarks.md).
HOG_SCALE = 1.1
# HOG is there for the pedestrians NanoDet passes over. A photo one person fills (NanoDet
# sure of a person whose box covers this share of it: a portrait, a bust) skips it: its
# 0.1 s was a fifth of the portrait's mask step (docs/benchmarks.md, HOG skipped in a photo
# one person fills). By height alone (0.6 of it) a man cut by the frame beside another
# skipped it too, and the other's ball, which a HOG window's pose call had added, was lost.
HOG_SKIP_AREA = 0.4
TILES = (3, 2)  # columns, rows of overlapping tiles, each searched for its most prominent person
TILE_OVERLAP = 0.25  # each tile reaches this share of a tile into its neighbours
# mediapipe's pose graph runs on one core: the candidates' pose calls run on this many
# threads, each with a graph of its own (0.71 -> 0.35 s for 18 calls on 2 cores).
POSE_THREADS = max(1, min(4, os.cpu_count() or 1))
FACE_CONFIDENCE = 0.5
HOG_MIN_WEIGHT = 0.5
# HOG's window (64 x 128 pixels) and padding: OpenCV's detector crashes the process on a
# smaller image (a segmentation fault below 128 rows, an assertion below 64 columns), so a
# panorama's or a strip's copy is padded to this size first.
HOG_MIN_SIZE = (64 + 16, 128 + 16)  # columns, rows
# The body detectors whose boxes become candidates: NanoDet's persons (relief.person_detector)
# and HOG's upright pedestrians (see docs/benchmarks.md for what each adds).
BODY_DETECTORS = ("nanodet", "hog")


@dataclass(frozen=True)
class Candidate:
    """A region of the photo that may hold a person: ``(x0, y0, x1, y1)`` in pixels."""

    box: tuple[int, int, int, int]
    source: str  # "whole photo", "face", "window", "tile", "body" (NanoDet) or "hog"
    face: tuple[float, float, float, float] | None = None  # a face candidate's face box (x0, y0, x1, y1)


@dataclass(frozen=True)
class Pose:
    """One person the pose landmarker found in an image: ``landmarks`` ``(33, 3)`` x and y in
    the image's pixels (also outside it, where the model places a landmark the frame cuts)
    and the landmark's visibility in [0, 1]; ``world`` ``(33, 3)`` metres from the hips'
    middle; ``segmentation`` ``(h, w)`` float32 probability in [0, 1] of this person."""

    landmarks: np.ndarray
    world: np.ndarray
    segmentation: np.ndarray


def close_with(owner, graphs: list, executor: ThreadPoolExecutor | None = None) -> weakref.finalize:
    """Close mediapipe's ``graphs`` (and shut ``executor`` down) when ``owner`` is collected.

    A mediapipe solution keeps its graph's memory (about 70 MB for the pose model) until it
    is closed, even when nothing refers to it any more: without this, every segmenter a
    long-lived process made (a test run, a library user's loop) stayed in memory, 240 MB each.
    Not at the interpreter's exit, where the process gives it all back anyway. Returns the
    finalizer: called, it closes them now (once)."""
    def close(graphs=graphs, executor=executor):
        if executor is not None:
            executor.shutdown(wait=False)
        for graph in graphs:
            graph.close()

    finalizer = weakref.finalize(owner, close)
    finalizer.atexit = False
    return finalizer


def load_mediapipe():
    """The mediapipe module; RuntimeError saying how to install it when it is missing."""
    try:
        import mediapipe as mp
    except ImportError as error:
        raise RuntimeError("automatic masks need mediapipe 0.10.21; run `make example` or install it with "
                           "`pip install --no-deps mediapipe==0.10.21` and the masks extra") from error
    return mp


def clip_box(box, cols: int, rows: int) -> tuple[int, int, int, int]:
    """``(x0, y0, x1, y1)`` cut to a ``cols`` x ``rows`` photo, as whole pixels.

    >>> clip_box((-3.5, 2.2, 12.9, 40), 10, 20)
    (0, 2, 10, 20)
    """
    x0, y0, x1, y1 = box
    return (int(max(0, x0)), int(max(0, y0)), int(min(cols, x1)), int(min(rows, y1)))


def body_box(box, cols: int, rows: int) -> tuple[int, int, int, int]:
    """A body detector's tight box ``(x0, y0, x1, y1)`` grown to the crop the pose model gets:
    a quarter of its width to each side, a tenth of its height above and below (the pose
    model wants some of the surroundings)."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    return clip_box((x0 - 0.25 * w, y0 - 0.1 * h, x1 + 0.25 * w, y1 + 0.1 * h), cols, rows)


def pad_to(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` (``(h, w, ...)``) padded at the bottom and right with its edge pixels to at
    least ``size`` = (columns, rows); unchanged when it is large enough. Coordinates in the
    padded image are those of the original.

    >>> pad_to(np.ones((2, 3), np.uint8), (4, 3)).shape
    (3, 4)
    """
    rows, cols = image.shape[:2]
    extra = (max(0, size[1] - rows), max(0, size[0] - cols))
    if extra == (0, 0):
        return image
    padding = [(0, extra[0]), (0, extra[1])] + [(0, 0)] * (image.ndim - 2)
    return np.ascontiguousarray(np.pad(image, padding, mode="edge"))


class Detectors:
    """The loaded detectors (see the module doc); every call takes an 8-bit ``(h, w, 3)`` copy."""

    hog_scale = HOG_SCALE
    hog_skip_area = HOG_SKIP_AREA

    def __init__(self, *, verbose: bool = False, bodies: tuple[str, ...] = BODY_DETECTORS):
        import cv2

        unknown = set(bodies) - {"nanodet", "hog"}
        if unknown:
            raise ValueError(f"unknown body detector(s) {', '.join(sorted(unknown))}; choose nanodet, hog")
        self.bodies = tuple(bodies)
        mp = load_mediapipe()
        self.verbose = verbose
        self.bones = sorted(mp.solutions.pose.POSE_CONNECTIONS)
        self._pose_graphs = queue.SimpleQueue()
        with third_party_quiet(verbose):
            graphs = [mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=True)
                      for _ in range(POSE_THREADS)]
        for graph in graphs:
            self._pose_graphs.put(graph)
        self._threads = ThreadPoolExecutor(POSE_THREADS, thread_name_prefix="pose")
        with third_party_quiet(verbose):
            self._faces = mp.solutions.face_detection.FaceDetection(model_selection=1,
                                                                    min_detection_confidence=FACE_CONFIDENCE)
            self._selfie = mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=0)
        close_with(self, graphs + [self._faces, self._selfie], self._threads)
        self._mesher = None  # relief.canvas.FaceMesher, loaded on first need
        self._hog = cv2.HOGDescriptor()
        self._hog.setSVMDetector(cv2.HOGDescriptor_getDefaultPeopleDetector())
        if "nanodet" in self.bodies:
            from relief.person_detector import PersonDetector

            self._nanodet = PersonDetector()

    def poses(self, image: np.ndarray) -> list[Pose]:
        """The most prominent person the pose model finds in an 8-bit ``(h, w, 3)`` image, as
        a list of none or one (a detector that finds several per call may give more).

        Safe from several threads (each call takes a free graph). It does not quiet the C
        libraries' messages itself: call it inside :meth:`quiet` or :meth:`map`."""
        rows, cols = image.shape[:2]
        graph = self._pose_graphs.get()
        try:
            found = graph.process(np.ascontiguousarray(image))
        finally:
            self._pose_graphs.put(graph)
        if found.pose_landmarks is None or found.segmentation_mask is None:
            return []
        return [Pose(np.array([(p.x * cols, p.y * rows, p.visibility) for p in found.pose_landmarks.landmark]),
                     np.array([(p.x, p.y, p.z) for p in found.pose_world_landmarks.landmark]),
                     found.segmentation_mask.astype(np.float32))]

    def map(self, function, items) -> list:
        """``[function(item) for item in items]``, run on the pose threads (``function`` may
        call :meth:`poses`), with the C libraries quiet. The results do not depend on the
        threads: each pose call is independent of the others (static image mode)."""
        with self.quiet():
            return list(self._threads.map(function, items))

    def quiet(self):
        """A block in which the C libraries' messages go nowhere (unless verbose); only the
        main thread may open one, as it redirects the process's file descriptors."""
        return third_party_quiet(self.verbose)

    def selfie(self, image: np.ndarray) -> np.ndarray | None:
        """The selfie segmentation's ``(h, w)`` person probability (None if it gives none)."""
        with third_party_quiet(self.verbose):
            return self._selfie.process(image).segmentation_mask

    def faces(self, work: np.ndarray) -> list[tuple[float, float, float, float]]:
        """The face detector's boxes ``(x0, y0, x1, y1)`` in pixels of the 8-bit ``(h, w, 3)`` copy."""
        rows, cols = work.shape[:2]
        with third_party_quiet(self.verbose):
            found = self._faces.process(work)
        boxes = []
        for detection in found.detections or []:
            box = detection.location_data.relative_bounding_box
            x, y = box.xmin * cols, box.ymin * rows
            boxes.append((x, y, x + box.width * cols, y + box.height * rows))
        return boxes

    def face_meshed(self, work: np.ndarray, box) -> bool:
        """Whether the face mesh places a face in the face detector's ``box`` of the 8-bit
        ``(h, w, 3)`` copy (:meth:`relief.canvas.FaceMesher.landmarks`; the mesh loads on
        first use)."""
        if self._mesher is None:
            from relief.canvas import FaceMesher

            with third_party_quiet(self.verbose):
                self._mesher = FaceMesher()
        with third_party_quiet(self.verbose):
            return self._mesher.landmarks(work, box) is not None

    def body_boxes(self, work: np.ndarray) -> dict[str, list[tuple[tuple[float, float, float, float], float]]]:
        """The body detectors' boxes on the 8-bit ``(h, w, 3)`` working copy, by detector:
        ``((x0, y0, x1, y1), score)`` in its pixels. NanoDet's down to ``VERIFY_SCORE`` (those
        over ``PERSON_SCORE`` become candidates; all of them vouch for a found person,
        :func:`relief.persons.explained`), HOG's windows over ``HOG_MIN_WEIGHT``, none
        where NanoDet is sure of a person whose box covers ``hog_skip_area`` of the copy."""
        from relief.person_detector import PERSON_SCORE, VERIFY_SCORE

        found = {}
        if "nanodet" in self.bodies:
            found["nanodet"] = self._nanodet.boxes(work, min_score=VERIFY_SCORE)
        if "hog" in self.bodies:
            area = self.hog_skip_area * work.shape[0] * work.shape[1]
            fills = any(score >= PERSON_SCORE and (x1 - x0) * (y1 - y0) >= area
                        for (x0, y0, x1, y1), score in found.get("nanodet", []))
            found["hog"] = [] if fills else self._hog_windows(work)
        return found

    def candidates(self, work: np.ndarray, bodies: dict | None = None) -> list[Candidate]:
        """The regions of the 8-bit ``(h, w, 3)`` working copy to search, whole photo first;
        ``bodies``: :meth:`body_boxes` of it when the caller has them already."""
        rows, cols = work.shape[:2]
        candidates = [Candidate((0, 0, cols, rows), "whole photo")]
        for x0, y0, x1, y1 in self.faces(work):
            x, y, w, h = x0, y0, x1 - x0, y1 - y0
            # A body below a face: about 3 face widths across and 8 face heights down.
            candidates.append(Candidate(clip_box((x - 1.6 * w, y - 0.8 * h, x + 2.6 * w, y + 8.0 * h), cols, rows),
                                        "face", face=(x0, y0, x1, y1)))
        for left in (0.0, 0.3, 0.6):
            candidates.append(Candidate(clip_box((left * cols, 0, (left + 0.4) * cols, rows), cols, rows), "window"))
        width, height = cols / TILES[0], rows / TILES[1]
        for i in range(TILES[0]):
            for j in range(TILES[1]):
                box = ((i - TILE_OVERLAP) * width, (j - TILE_OVERLAP) * height,
                       (i + 1 + TILE_OVERLAP) * width, (j + 1 + TILE_OVERLAP) * height)
                candidates.append(Candidate(clip_box(box, cols, rows), "tile"))
        bodies = self.body_boxes(work) if bodies is None else bodies
        return candidates + self._nanodet_bodies(work, bodies.get("nanodet", [])) + \
            self._hog_bodies(work, bodies.get("hog", []))

    def _nanodet_bodies(self, work: np.ndarray, boxes: list) -> list[Candidate]:
        from relief.person_detector import PERSON_SCORE

        rows, cols = work.shape[:2]
        return [Candidate(body_box(box, cols, rows), "body") for box, score in boxes if score > PERSON_SCORE]

    def _hog_windows(self, work: np.ndarray) -> list[tuple[tuple[float, float, float, float], float]]:
        small, factor = detector_copy(work.astype(np.float32) / 255.0, HOG_SIDE)
        small = pad_to(small, HOG_MIN_SIZE)
        boxes, weights = self._hog.detectMultiScale(small, winStride=(8, 8), padding=(8, 8), scale=self.hog_scale)
        return [(tuple(float(v) / factor for v in (x, y, x + w, y + h)), float(weight))
                for (x, y, w, h), weight in zip(boxes, np.ravel(weights)) if weight >= HOG_MIN_WEIGHT]

    def _hog_bodies(self, work: np.ndarray, windows: list) -> list[Candidate]:
        rows, cols = work.shape[:2]
        return [Candidate(body_box(box, cols, rows), "hog") for box, _ in windows]

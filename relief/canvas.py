"""The canvases: a dense face depth and a body depth from detectors trained on real photos.

For each face box (the face detector's, on a person), mediapipe's face mesh (0.10.21,
in its wheel) is run on the box's crop, enlarged and scaled to :data:`CROP_SIDE` pixels:
468 landmarks with a relative depth. Rasterised over the canonical face mesh's 898
triangles (``relief/models/face_mesh_triangles.json``, from the npm package
``@mediapipe/face_mesh``, Apache-2.0) they give the face's nearness at every pixel it
covers, in photo pixels: a nose, eye sockets, lips and chin that the relief network,
trained on renders, does not yet give real photos. Where the mesh finds no face the
canvas is empty there and the face is flagged.

mediapipe is imported on first use; importing this module loads neither it nor torch.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relief.core.raster import rasterise_depth
from relief.detectors import close_with
from relief.labels import ids_present

TRIANGLES_FILE = Path(__file__).parent / "models" / "face_mesh_triangles.json"
# The crop around a face box: this many box sides, so the whole head and chin are in it.
CROP_SCALE = 1.8
# The mesh model works at 192x192; a larger crop keeps small faces' landmarks steady.
CROP_SIDE = 256
MIN_FACE_PX = 12  # a face box narrower than this has no usable mesh


@dataclass
class FaceCanvas:
    """The faces' depth in photo pixels.

    Attributes:
        depth: ``(H, W)`` float32 nearness (larger is nearer), in pixels, over the smooth
            surface through each face's outline (so 0 along the outline: the face's own
            relief, not its tilt), and 0 outside the faces.
        covered: ``(H, W)`` bool, the pixels a face mesh covers.
        found: one flag per face box: True where the mesh found the face.
        landmarks: per found face, ``(468, 3)`` columns, rows and nearness in photo pixels.
    """

    depth: np.ndarray
    covered: np.ndarray
    found: list[bool] = field(default_factory=list)
    landmarks: list[np.ndarray] = field(default_factory=list)


def face_triangles() -> np.ndarray:
    """The canonical face mesh's triangles, ``(898, 3)`` landmark indices."""
    return np.asarray(json.loads(TRIANGLES_FILE.read_text())["triangles"], dtype=np.int64)


class FaceMesher:
    """mediapipe's face mesh, loaded once, for :meth:`canvas`."""

    def __init__(self):
        import mediapipe as mp

        self._mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                                     refine_landmarks=False, min_detection_confidence=0.3)
        close_with(self, [self._mesh])
        self.triangles = face_triangles()
        self.outline = np.array(sorted({i for edge in mp.solutions.face_mesh.FACEMESH_FACE_OVAL for i in edge}))

    def landmarks(self, rgb: np.ndarray, box) -> np.ndarray | None:
        """The face in ``box`` (``x0, y0, x1, y1`` pixels) as ``(468, 3)`` columns, rows and
        nearness in photo pixels, or None where the mesh finds no face."""
        x0, y0, x1, y1 = (float(v) for v in box)
        side = max(x1 - x0, y1 - y0)
        if side < MIN_FACE_PX:
            return None
        rows, cols = rgb.shape[:2]
        half = CROP_SCALE * side / 2
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        left, top = int(round(cx - half)), int(round(cy - half))
        size = int(round(2 * half))
        # Pad with edge colours where the crop leaves the photo, so the face stays centred.
        crop = _crop(rgb, left, top, size)
        if crop.dtype != np.uint8:  # a photo as floats in [0, 1]
            crop = _to_uint8(crop)
        from PIL import Image

        scaled = np.asarray(Image.fromarray(crop).resize((CROP_SIDE, CROP_SIDE), Image.Resampling.BILINEAR))
        result = self._mesh.process(np.ascontiguousarray(scaled))
        if not result.multi_face_landmarks:
            return None
        points = np.array([(p.x, p.y, p.z) for p in result.multi_face_landmarks[0].landmark[:468]])
        # x and y are shares of the crop, z the same scale as x (smaller is nearer).
        return np.column_stack([left + points[:, 0] * size - 0.5, top + points[:, 1] * size - 0.5,
                                -points[:, 2] * size])

    def _rasterise(self, points: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """The face's depth and coverage in the photo: rasterised over the face's bounding box
        at most :data:`RASTER_SIDE` pixels across, then resized to the photo's pixels
        (linear; the depth is piecewise linear and is smoothed afterwards anyway)."""
        rows, cols = shape
        x0, y0 = np.floor(points[:, :2].min(axis=0)).astype(int)
        x1, y1 = np.ceil(points[:, :2].max(axis=0)).astype(int)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, cols - 1), min(y1, rows - 1)
        depth, covered = np.zeros(shape, np.float32), np.zeros(shape, bool)
        if x1 <= x0 or y1 <= y0:
            return depth, covered
        width, height = x1 - x0 + 1, y1 - y0 + 1
        step = max(width, height) / RASTER_SIDE if max(width, height) > RASTER_SIDE else 1.0
        small = (height, width) if step == 1.0 else (int(np.ceil(height / step)) + 1, int(np.ceil(width / step)) + 1)
        local = np.column_stack([(points[:, 0] - x0) / step, (points[:, 1] - y0) / step, points[:, 2]])
        patch, patch_covered = rasterise_depth(local, self.triangles, small)
        if step > 1.0:
            # Sample the small patch at every photo pixel of the box (linear, edge-clamped).
            yy, xx = np.arange(height) / step, np.arange(width) / step
            patch = _bilinear_at(patch, yy, xx).astype(np.float32)
            patch_covered = _bilinear_at(patch_covered.astype(np.float64), yy, xx) > 0.5
        depth[y0:y1 + 1, x0:x1 + 1] = np.where(patch_covered, patch, 0.0)
        covered[y0:y1 + 1, x0:x1 + 1] = patch_covered
        return depth, covered

    def canvas(self, rgb: np.ndarray, boxes) -> FaceCanvas:
        """The face canvas of ``rgb`` (``(H, W, 3)`` uint8, or floats in [0, 1]) for the face ``boxes``."""
        rows, cols = rgb.shape[:2]
        depth = np.zeros((rows, cols), np.float32)
        covered = np.zeros((rows, cols), bool)
        found, landmarks = [], []
        for box in boxes:
            points = self.landmarks(rgb, box)
            found.append(points is not None)
            if points is None:
                continue
            points = relative_to_outline(points, self.outline)
            landmarks.append(points)
            face_depth, face_covered = self._rasterise(points, (rows, cols))
            # Where two faces overlap, the nearer one.
            nearer = face_covered & (~covered | (face_depth > depth))
            depth[nearer], covered[nearer] = face_depth[nearer], True
        depth = np.where(covered, np.maximum(depth, 0.0), 0.0).astype(np.float32)
        return FaceCanvas(depth, covered, found, landmarks)


RASTER_SIDE = 128  # a face is rasterised at most this many pixels across, then resized


def _bilinear_at(values: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``(h, w)`` values sampled bilinearly on the grid of fractional ``rows`` x ``cols``
    (clamped to the edges): ``(len(rows), len(cols))`` float64. Bilinear interpolation is
    separable, so this is one linear pass along each axis (scipy's ``map_coordinates`` with
    ``order=1, mode="nearest"`` on the full grid gives the same, several times slower)."""
    def along(v: np.ndarray, at: np.ndarray, axis: int) -> np.ndarray:
        n = v.shape[axis]
        at = np.clip(at, 0.0, n - 1)
        low = np.minimum(np.floor(at).astype(np.int64), max(n - 2, 0))
        high = np.minimum(low + 1, n - 1)
        t = at - low
        shape = (-1, 1) if axis == 0 else (1, -1)
        return np.take(v, low, axis=axis) * (1.0 - t).reshape(shape) + np.take(v, high, axis=axis) * t.reshape(shape)

    return along(along(np.asarray(values, np.float64), rows, 0), cols, 1)


def relative_to_outline(points: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """``points`` (``(N, 3)``: column, row, nearness) with the nearness measured from the
    quadratic surface that fits the ``outline`` landmarks best (least squares): 0 along the
    face's outline, the nose and lips above it.

    >>> yy, xx = np.mgrid[-2:3, -2:3].reshape(2, -1).astype(float)
    >>> p = np.column_stack([xx, yy, 1 + 0.5 * xx - 0.1 * yy ** 2])
    >>> ring = np.flatnonzero((np.abs(xx) == 2) | (np.abs(yy) == 2))
    >>> float(np.abs(relative_to_outline(p, ring)[:, 2]).max()) < 1e-9
    True
    """
    points = np.asarray(points, np.float64).copy()
    centre = points[outline, :2].mean(axis=0)
    scale = max(float(np.ptp(points[outline, :2], axis=0).max()), 1e-6)
    x, y = ((points[:, :2] - centre) / scale).T

    def basis(i):
        return np.column_stack([np.ones_like(x[i]), x[i], y[i], x[i] ** 2, x[i] * y[i], y[i] ** 2])

    coefficients, *_ = np.linalg.lstsq(basis(outline), points[outline, 2], rcond=None)
    points[:, 2] -= basis(slice(None)) @ coefficients
    return points


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
    """``np.rint(np.clip(rgb, 0, 1) * 255)`` as uint8 for float ``(H, W, C)`` values, worked in
    one buffer of their type."""
    scaled = np.clip(rgb, 0, 1)
    scaled *= 255
    return np.rint(scaled, out=scaled).astype(np.uint8)


def _crop(rgb: np.ndarray, left: int, top: int, size: int) -> np.ndarray:
    """The ``size`` square from ``(left, top)``, edge pixels repeated where it leaves the photo
    (``(H, W, C)``)."""
    rows, cols = rgb.shape[:2]
    if left >= 0 and top >= 0 and left + size <= cols and top + size <= rows:
        return np.ascontiguousarray(rgb[top:top + size, left:left + size])  # inside: a plain slice
    if top < rows and left < cols and top + size > 0 and left + size > 0 and rgb.shape[2] <= 4:
        # Overlapping the photo: its part, padded by OpenCV (a tenth of the time of the
        # indexing below for a bust's crop, which leaves the photo on three sides).
        import cv2

        inside = np.ascontiguousarray(rgb[max(top, 0):top + size, max(left, 0):left + size])
        padded = cv2.copyMakeBorder(inside, max(0, -top), max(0, top + size - rows), max(0, -left),
                                    max(0, left + size - cols), cv2.BORDER_REPLICATE)
        return padded.reshape(size, size, rgb.shape[2])
    r = np.clip(np.arange(top, top + size), 0, rows - 1)
    c = np.clip(np.arange(left, left + size), 0, cols - 1)
    return np.ascontiguousarray(rgb[r[:, None], c[None, :]])


# The body canvas: capsules along the pose model's bones, in metres (an adult's; the pose
# model's world landmarks are in metres too, so a child's come out smaller by themselves).
# mediapipe pose landmark indices: 0 nose, 7/8 ears, 11/12 shoulders, 13/14 elbows, 15/16
# wrists, 23/24 hips, 25/26 knees, 27/28 ankles.
BODY_CAPSULES = (
    ((11, 13), 0.050), ((13, 15), 0.040), ((12, 14), 0.050), ((14, 16), 0.040),  # arms
    ((23, 25), 0.080), ((25, 27), 0.055), ((24, 26), 0.080), ((26, 28), 0.055),  # legs
    ((11, 12), 0.070), ((23, 24), 0.090),  # shoulders, hips
)
TORSO_RADIUS_M = 0.13  # the chest and belly: a capsule from the shoulders' to the hips' middle
HEAD_RADIUS_M = 0.105
NECK_RADIUS_M = 0.055
# A person's pose is looked for in its box grown by the first of these shares on each side,
# then by the next where the pose model finds no body: its detector fails now and then on
# one framing and not on the next (a man from behind in OpenCV's basketball1, a pedestrian
# in a video frame: 31 of 33 persons of the real photos found at 0.15 alone, 33 with the
# retries; each costs one pose call, only where the first found none).
BODY_MARGINS = (0.15, 0.3, 0.05)
POSE_SIDE = 256


@dataclass
class BodyCanvas:
    """The persons' bodies as depth, in the canvas's pixels (the photo's, or those of the
    smaller copy :meth:`BodyPoser.canvas` was asked for).

    Attributes:
        depth: ``(H, W)`` float32 nearness (larger is nearer) of the nearest body, in pixels
            of that body's own scale, measured from the body's hips; 0 where no body.
        covered: ``(H, W)`` bool, where a body's capsules cover the pixel.
        order: the person ids, nearest first, by where their feet are (the lowest ankle, heel
            or toe landmark, placed by the pose model also where the frame cuts them): on
            a ground plane seen from above it, the lower in the picture is the nearer (right
            in 33 of 37 rendered views of two or more persons, against 23 by the bodies'
            scale: ``benchmarks/canvases.py --scenes 10 --every 3``).
        feet: person id -> the row of that lowest foot landmark, pixels.
        found: person id -> True where the pose model found that person's body.
        scale: person id -> pixels per metre of the body (0 where not found).
    """

    depth: np.ndarray
    covered: np.ndarray
    order: list[int] = field(default_factory=list)
    found: dict[int, bool] = field(default_factory=dict)
    scale: dict[int, float] = field(default_factory=dict)
    feet: dict[int, float] = field(default_factory=dict)


class BodyPoser:
    """mediapipe's pose model (full, in the wheel), loaded once, for :meth:`canvas`."""

    def __init__(self):
        import mediapipe as mp

        self._pose = mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, enable_segmentation=False)
        close_with(self, [self._pose])

    def skeleton(self, rgb: np.ndarray, person: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The pose of the person in the bool mask ``person``: ``(33, 2)`` columns and rows in
        photo pixels and ``(33, 3)`` world landmarks in metres (x right, y down, z away from
        the camera, from the hips' middle), or None where the pose model finds none. The
        photo outside the person is greyed, so that the model looks at this person only; the
        crop is framed by each of :data:`BODY_MARGINS` in turn until a body is found."""
        if np.count_nonzero(person) < 50:
            return None
        # The box from the rows and columns the person reaches (a tenth of the time of the
        # coordinates of its pixels).
        rows_idx, cols_idx = np.flatnonzero(person.any(axis=1)), np.flatnonzero(person.any(axis=0))
        image = rgb if rgb.dtype == np.uint8 else _to_uint8(rgb)
        for margin in BODY_MARGINS:
            found = self._skeleton_in(image, person, (rows_idx[0], rows_idx[-1] + 1,
                                                      cols_idx[0], cols_idx[-1] + 1), margin)
            if found is not None:
                return found
        return None

    def _skeleton_in(self, image: np.ndarray, person: np.ndarray, box, margin: float
                     ) -> tuple[np.ndarray, np.ndarray] | None:
        """:meth:`skeleton` on the square around ``box`` (rows, then columns, ends
        exclusive) grown by ``margin`` of its side on each side, ``image`` 8-bit."""
        y0, y1, x0, x1 = box
        side = max(y1 - y0, x1 - x0)
        half = side / 2 + int(margin * side)
        cy, cx = (y0 + y1) / 2, (x0 + x1) / 2
        top, left, size = int(round(cy - half)), int(round(cx - half)), int(round(2 * half))
        import cv2

        keep = np.ascontiguousarray(_crop(person.astype(np.uint8)[..., None], left, top, size)[..., 0])
        # Grey, and the person's pixels on it: OpenCV's masked copy (a thirtieth of the time
        # of numpy's, which broadcasts the mask over the channels).
        crop = cv2.copyTo(_crop(image, left, top, size), keep, np.full((size, size, 3), 127, np.uint8))
        from PIL import Image

        scaled = np.asarray(Image.fromarray(crop).resize((POSE_SIDE, POSE_SIDE), Image.Resampling.BILINEAR))
        result = self._pose.process(np.ascontiguousarray(scaled))
        if result.pose_landmarks is None or result.pose_world_landmarks is None:
            return None
        image_points = np.array([(left + p.x * size - 0.5, top + p.y * size - 0.5)
                                 for p in result.pose_landmarks.landmark])
        world = np.array([(p.x, p.y, p.z) for p in result.pose_world_landmarks.landmark])
        return image_points, world

    def canvas(self, rgb: np.ndarray, instances: np.ndarray, side: int | None = None) -> BodyCanvas:
        """The body canvas of the persons of ``instances`` (``(H, W)`` ids, 0 = background),
        at the photo's size or, with ``side``, worked out on a copy of at most ``side``
        pixels on its long side (a 12 MP photo's took 2.7 s at full size, for a network that
        reads it at 384 px; the segmenter found the persons at 768 px)."""
        if side and max(instances.shape) > side:
            import cv2

            from relief.core.resample import detector_copy

            rgb, _ = detector_copy(rgb if rgb.dtype != np.uint8 else rgb.astype(np.float32) / 255.0, side)
            instances = cv2.resize(instances.astype(np.uint8), (rgb.shape[1], rgb.shape[0]),
                                   interpolation=cv2.INTER_NEAREST)
        rows, cols = instances.shape
        depth = np.zeros((rows, cols), np.float32)
        covered = np.zeros((rows, cols), bool)
        found, scale, feet, bodies = {}, {}, {}, {}
        for person in ids_present(instances):
            pose = self.skeleton(rgb, instances == person)
            found[person], scale[person] = pose is not None, 0.0
            if pose is None:
                continue
            points, world = pose
            pixels_per_metre = body_scale(points, world)
            scale[person], feet[person] = pixels_per_metre, float(points[27:33, 1].max())
            bodies[person] = body_depth(points, world, pixels_per_metre, (rows, cols))
        # Nearest first; a nearer body covers a farther one where both are.
        order = sorted(bodies, key=lambda k: -feet[k])
        for person in reversed(order):
            body, body_covered = bodies[person]
            depth[body_covered], covered[body_covered] = body[body_covered], True
        return BodyCanvas(depth, covered, order, found, scale, feet)


def body_scale(points: np.ndarray, world: np.ndarray) -> float:
    """Pixels per metre of a body: the least-squares scale between its world landmarks'
    ``x, y`` and their image positions (centred), over the torso and limbs (not the face's
    landmarks, crowded into a few pixels).

    >>> w = np.random.default_rng(0).normal(size=(33, 3))
    >>> round(body_scale(w[:, :2] * 250 + 40, w), 6)
    250.0
    """
    body = np.arange(11, 33)
    p = points[body] - points[body].mean(axis=0)
    q = world[body, :2] - world[body, :2].mean(axis=0)
    return float(max((p * q).sum() / max((q * q).sum(), 1e-9), 1e-6))


def body_depth(points: np.ndarray, world: np.ndarray, pixels_per_metre: float, shape: tuple[int, int]
               ) -> tuple[np.ndarray, np.ndarray]:
    """A body of capsules along the bones (:func:`body_capsules`) seen along the camera's axis:
    its nearness (pixels, from the hips' middle) and coverage, ``(H, W)`` float32 and bool."""
    depth = np.full(shape, -np.inf)
    for a, b, radius in body_capsules(points, world, pixels_per_metre):
        box = capsule_box(a, b, radius, shape)
        if box is None:
            continue
        y0, y1, x0, x1 = box
        # A column of rows and a row of columns: every step broadcasts them to the patch.
        inside, surface = capsule_surface(np.arange(x0, x1, dtype=np.float64)[None, :],
                                          np.arange(y0, y1, dtype=np.float64)[:, None], a, b, radius)
        patch = depth[y0:y1, x0:x1]
        np.maximum(patch, surface, out=patch, where=inside)
    covered = np.isfinite(depth)
    return np.where(covered, depth, 0.0).astype(np.float32), covered


def body_capsules(points: np.ndarray, world: np.ndarray, pixels_per_metre: float
                  ) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The body's capsules (:data:`BODY_CAPSULES`, a torso, a neck and a head) as ``(a, b,
    radius)``: their ends' column, row and nearness (``-z`` times ``pixels_per_metre``, from
    the hips' middle) and their radii, all in pixels."""
    joints = np.column_stack([points, -world[:, 2] * pixels_per_metre])

    def middle(a, b):
        return (joints[a] + joints[b]) / 2

    segments = [(joints[a], joints[b], r) for (a, b), r in BODY_CAPSULES]
    shoulders, hips = middle(11, 12), middle(23, 24)
    head = (joints[0] + joints[7] + joints[8]) / 3
    segments += [(shoulders, hips, TORSO_RADIUS_M), (shoulders, head, NECK_RADIUS_M), (head, head, HEAD_RADIUS_M)]
    return [(a, b, radius_m * pixels_per_metre) for a, b, radius_m in segments]


def capsule_box(a: np.ndarray, b: np.ndarray, radius: float, shape: tuple[int, int]
                ) -> tuple[int, int, int, int] | None:
    """The rows and columns ``(y0, y1, x0, x1)`` (ends exclusive) of a capsule's pixels in an
    image of ``shape``; None where it misses the image."""
    rows, cols = shape
    x0, x1 = int(max(min(a[0], b[0]) - radius, 0)), int(min(max(a[0], b[0]) + radius + 1, cols))
    y0, y1 = int(max(min(a[1], b[1]) - radius, 0)), int(min(max(a[1], b[1]) + radius + 1, rows))
    return None if x1 <= x0 or y1 <= y0 else (y0, y1, x0, x1)


def capsule_surface(x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Where pixel centres ``(x, y)`` (arrays that broadcast together) see a capsule, and the
    nearness of its near surface there: a pixel within ``radius`` of the segment from ``a``
    to ``b`` in the image sees it, at the segment's nearness there plus the half chord."""
    axis = b[:2] - a[:2]
    length = float(axis @ axis)
    t = np.clip(((x - a[0]) * axis[0] + (y - a[1]) * axis[1]) / length, 0, 1) if length > 1e-9 else 0.0 * x
    gap = (x - (a[0] + t * axis[0])) ** 2 + (y - (a[1] + t * axis[1])) ** 2
    return gap < radius ** 2, a[2] + t * (b[2] - a[2]) + np.sqrt(np.clip(radius ** 2 - gap, 0, None))

"""The face canvas: a dense face depth from a detector trained on real photos.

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
    """mediapipe's face mesh, loaded once, for :func:`face_canvas`."""

    def __init__(self):
        import mediapipe as mp

        self._mesh = mp.solutions.face_mesh.FaceMesh(static_image_mode=True, max_num_faces=1,
                                                     refine_landmarks=False, min_detection_confidence=0.3)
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
            crop = np.rint(np.clip(crop, 0.0, 1.0) * 255).astype(np.uint8)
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
        from scipy import ndimage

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
            yy, xx = np.mgrid[0:height, 0:width].astype(np.float64) / step
            patch = ndimage.map_coordinates(patch, [yy, xx], order=1, mode="nearest").astype(np.float32)
            patch_covered = ndimage.map_coordinates(patch_covered.astype(np.float32), [yy, xx], order=1,
                                                    mode="nearest") > 0.5
        depth[y0:y1 + 1, x0:x1 + 1] = np.where(patch_covered, patch, 0.0)
        covered[y0:y1 + 1, x0:x1 + 1] = patch_covered
        return depth, covered

    def canvas(self, rgb: np.ndarray, boxes) -> FaceCanvas:
        """:func:`face_canvas` with this mesher."""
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


def face_canvas(rgb: np.ndarray, boxes, mesher: FaceMesher | None = None) -> FaceCanvas:
    """The face canvas of ``rgb`` (``(H, W, 3)`` uint8, or floats in [0, 1]) for the face ``boxes``."""
    return (mesher or FaceMesher()).canvas(rgb, boxes)


def _crop(rgb: np.ndarray, left: int, top: int, size: int) -> np.ndarray:
    rows, cols = rgb.shape[:2]
    r = np.clip(np.arange(top, top + size), 0, rows - 1)
    c = np.clip(np.arange(left, left + size), 0, cols - 1)
    return np.ascontiguousarray(rgb[r[:, None], c[None, :]])

"""The face canvas: mediapipe's face mesh on real photos, rasterised to a face depth, and its
depth added to the relief (the composition's --face-depth)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from relief.canvas import FaceCanvas, FaceMesher, face_triangles
from relief.core.compose import add_face_depth
from relief.photos import read_photo

ROOT = Path(__file__).resolve().parents[1]
PORTRAIT = ROOT / "examples" / "photos" / "grace_hopper.jpg"
NOSE_TIP = 1  # mediapipe's face mesh landmark on the tip of the nose


@pytest.fixture(scope="module")
def mesher():
    pytest.importorskip("mediapipe")
    return FaceMesher()


@pytest.fixture(scope="module")
def portrait():
    from relief.persons import PersonSegmenter

    rgb = read_photo(PORTRAIT).rgb
    return rgb, PersonSegmenter().faces(rgb)


def test_the_topology_is_the_canonical_face_mesh():
    triangles = face_triangles()
    assert triangles.shape == (898, 3) and triangles.min() == 0 and triangles.max() == 467
    # A closed-up surface: every edge is shared by at most two triangles.
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2


def test_the_portrait_face_has_its_nose_nearest_and_its_outline_at_zero(mesher, portrait):
    rgb, boxes = portrait
    assert len(boxes) == 1
    canvas = mesher.canvas(rgb, boxes)
    assert canvas.found == [True]
    points = canvas.landmarks[0]
    x0, y0, x1, y1 = boxes[0]
    # The mesh lies on the detector's face, and the nose tip is the nearest landmark but few.
    assert x0 - 10 < points[NOSE_TIP, 0] < x1 + 10 and y0 - 10 < points[NOSE_TIP, 1] < y1 + 10
    assert points[NOSE_TIP, 2] >= np.percentile(points[:, 2], 98)
    # The depth is measured from the outline: about 0 along it, and covers about the face box.
    assert np.abs(points[mesher.outline, 2]).mean() < 0.05 * points[:, 2].max()
    area = (x1 - x0) * (y1 - y0)
    assert 0.6 * area < canvas.covered.sum() < 2.5 * area
    row, col = int(round(points[NOSE_TIP, 1])), int(round(points[NOSE_TIP, 0]))
    assert canvas.depth[row, col] >= np.percentile(canvas.depth[canvas.covered], 95)
    assert (canvas.depth[~canvas.covered] == 0).all()


@pytest.mark.parametrize("scale", [0.35, 1.0, 2.5])
def test_small_and_large_faces_give_the_same_canvas_shape(mesher, portrait, scale):
    from PIL import Image

    rgb, boxes = portrait
    rows, cols = rgb.shape[:2]
    size = (round(cols * scale), round(rows * scale))
    scaled = np.asarray(Image.fromarray((rgb * 255).astype(np.uint8)).resize(size, Image.Resampling.BILINEAR))
    box = tuple(v * scale for v in boxes[0])
    canvas = mesher.canvas(scaled, [box])
    assert canvas.found == [True] and canvas.depth.shape == scaled.shape[:2]
    # The mesh covers most of the face box at every resolution, rasterised small or resized.
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    share = canvas.covered[y0:y1, x0:x1].mean()
    assert 0.45 < share < 0.95, share


def test_a_box_without_a_face_is_flagged_and_leaves_the_canvas_empty(mesher, portrait):
    rgb, boxes = portrait
    rows, cols = rgb.shape[:2]
    background = (0, rows - 120, 100, rows - 20)  # the portrait's lower left corner: a uniform
    canvas = mesher.canvas(rgb, [background])
    assert canvas.found == [False] and not canvas.covered.any() and not canvas.depth.any()
    both = mesher.canvas(rgb, [background, boxes[0]])
    assert both.found == [False, True] and both.covered.any()


def test_face_depth_raises_the_face_relief_and_zero_changes_nothing(mesher, portrait, tmp_path):
    from relief.pipeline import PhotoRunner
    from relief.predict import PredictConfig

    runner = PhotoRunner(PredictConfig())
    meshed, with_face = runner.relief(PORTRAIT, tmp_path)
    assert meshed.composition["faces_meshed"] == 1 and meshed.composition["face_depth_added"]
    runner.config = replace(runner.config, face_depth=0.0)
    result, without = runner.relief(PORTRAIT, tmp_path)
    # The canvas-conditioned default meshes the face for its network all the same.
    assert not result.composition["face_depth_added"]
    rgb, boxes = portrait
    canvas = mesher.canvas(rgb, boxes)
    # The relief follows the face mesh more closely with it: high-passed, the two correlate.
    from scipy.ndimage import gaussian_filter

    sigma = 0.1 * (boxes[0][2] - boxes[0][0])
    region = canvas.covered & (without > 0)

    def correlation(height):
        ours = height - gaussian_filter(height, sigma)
        theirs = canvas.depth - gaussian_filter(canvas.depth, sigma)
        return np.corrcoef(ours[region], theirs[region])[0, 1]

    # (measured 0.41 -> 0.44 with the v3 default, whose network already follows the face
    # canvas; v2's never saw it and the margin was 0.05.)
    assert correlation(with_face) > correlation(without) + 0.02
    # Away from the face nothing changed but the scale.
    far = without > 0
    far[: int(boxes[0][3]) + 60] = False
    ratio = with_face[far] / without[far]
    assert np.ptp(ratio) < 0.05 * ratio.mean()


def _face(tilt: float = 0.0, size: int = 50) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """A face-like canvas on a disc of radius 15 at (25, 25): a dome with walls at its edge
    (a hemisphere's), a nose bump at (25, 25) and an eye socket at (18, 19), tilted by
    ``tilt`` pixels of height per pixel; its depth, coverage and the grid."""
    yy, xx = np.mgrid[:size, :size].astype(float)
    r2 = (yy - 25) ** 2 + (xx - 25) ** 2
    covered = r2 < 15 ** 2
    dome = np.sqrt(np.clip(15 ** 2 - r2, 0, None))
    nose = 4 * np.exp(-r2 / 8)
    socket = -2 * np.exp(-((yy - 18) ** 2 + (xx - 19) ** 2) / 6)
    depth = np.where(covered, dome + nose + socket + tilt * (xx - 10), 0.0)
    return depth, covered, (yy, xx)


def test_add_face_depth_is_zero_outside_the_mask_and_never_below_the_base():
    height = np.zeros((50, 50))
    mask = np.zeros((50, 50), bool)
    mask[5:45, 5:45] = True
    height[mask] = 1.0
    depth, covered, _ = _face()
    out = add_face_depth(height, mask, depth, covered, amount=2.0, face_px=30)
    assert (out[~mask] == 0).all() and (out >= 0).all()
    assert out[25, 25] > 1.0 and not np.array_equal(out, height)
    assert np.array_equal(add_face_depth(height, mask, depth, covered, amount=0.0, face_px=30), height)
    empty = FaceCanvas(np.zeros((50, 50), np.float32), np.zeros((50, 50), bool), [False])
    assert np.array_equal(add_face_depth(height, mask, empty.depth, empty.covered, amount=1.0, face_px=30), height)


def test_the_face_depth_adds_its_features_not_its_dome_or_tilt():
    """The canvas's nose and eye socket are added, not its dome (the head has one): the nose
    is the highest point and the socket sinks (the dome raised it before); nothing of a face
    turned from the camera, whose canvas is a wedge (it stood on scikit-image's cameraman's
    head as a disc), half of one half turned, and nothing of a featureless bowl."""
    height = np.ones((50, 50))
    mask = height > 0
    depth, covered, (yy, xx) = _face()
    added = add_face_depth(height, mask, depth, covered, amount=1.0, face_px=30) - height
    assert np.unravel_index(np.argmax(added), added.shape) in {(25, 25), (24, 25), (25, 24), (26, 25), (25, 26)}
    assert added[18, 19] < -0.1  # the socket sinks
    turned, covered, _ = _face(tilt=0.8)
    assert np.array_equal(add_face_depth(height, mask, turned, covered, amount=1.0, face_px=30), height)
    half_turned, covered, _ = _face(tilt=0.45)
    half = add_face_depth(height, mask, half_turned, covered, amount=1.0, face_px=30) - height
    assert 0.3 * added.max() < half.max() < 0.7 * added.max()
    bowl = np.where(covered, 0.02 * ((yy - 25) ** 2 + (xx - 25) ** 2), 0.0)
    assert np.array_equal(add_face_depth(height, mask, bowl, covered, amount=1.0, face_px=30), height)


def test_an_untrained_conditioned_snet_gives_the_dome_fallback_on_a_real_photo(tmp_path):
    """relief-predict with an SNet conditioned on the canvases: the face and body canvases
    are made and handed to it; untrained, its relief is the dome network's exactly."""
    import torch

    from relief.model import save_model
    from relief.networks import build_network
    from relief.pipeline import PhotoRunner
    from relief.predict import PredictConfig

    torch.manual_seed(0)
    reliefs, reports = {}, {}
    for variant in ("tiny-dome", "tiny-canvas"):
        weights, _ = save_model(tmp_path / variant, build_network(variant).eval(), variant,
                                {"stage": "snet-l2", "trained_resolution": 256})
        config = PredictConfig(model=str(weights), face_depth=0.0, face_emphasis=0.0)
        runner = PhotoRunner(config)
        result, reliefs[variant] = runner.relief(PORTRAIT, tmp_path / f"out-{variant}")
        reports[variant] = result.composition
    record = reports["tiny-canvas"]["network_canvases"]
    assert record["faces_meshed"] == 1 and record["bodies_found"] == 1 and record["order"] == [1]
    assert "network_canvases" not in reports["tiny-dome"]
    assert np.array_equal(reliefs["tiny-dome"], reliefs["tiny-canvas"])


def test_a_large_photos_network_canvases_are_at_the_body_canvass_size():
    """relief-predict draws a large photo's body canvas at SNet's largest size; the face canvas
    (drawn at the photo's size for the composition) is shrunk to it, its depth with the pixels."""
    from relief.canvas import BodyCanvas, FaceCanvas
    from relief.pipeline import _network_canvas

    depth = np.zeros((2000, 1500), np.float32)
    depth[400:800, 600:900] = 40.0  # a face 40 px deep at the photo's size
    face = FaceCanvas(depth, depth > 0, [True])
    body = BodyCanvas(np.full((1000, 750), 3.0, np.float32), np.ones((1000, 750), bool))
    canvas = _network_canvas(face, body)
    assert canvas.shape == (4, 1000, 750)
    assert canvas[0, 300, 375] == 20.0 and canvas[1, 300, 375] == 1.0 and canvas[1].sum() == 200 * 150
    assert (canvas[2] == 3.0).all() and (canvas[3] == 1.0).all()
    empty = _network_canvas(None, body)
    assert not empty[:2].any() and (empty[2] == 3.0).all()


def test_the_face_patch_is_resampled_as_scipy_would():
    """The separable bilinear resampling of a rasterised face patch equals scipy's
    map_coordinates (order 1, edges clamped) on the full grid."""
    from scipy import ndimage

    from relief.canvas import _bilinear_at

    patch = np.random.default_rng(3).random((40, 31))
    rows, cols = np.arange(500) / 12.5, np.arange(380) / 12.5
    yy, xx = np.meshgrid(rows, cols, indexing="ij")
    expected = ndimage.map_coordinates(patch, [yy, xx], order=1, mode="nearest")
    assert np.allclose(_bilinear_at(patch, rows, cols), expected, atol=1e-12)
    assert _bilinear_at(np.ones((1, 1)), np.array([0.0, 0.5]), np.array([0.0])).tolist() == [[1.0], [1.0]]


@pytest.mark.parametrize("chunk", [None, 5])
def test_the_rasterised_depth_is_the_nearest_triangle_at_every_pixel(monkeypatch, chunk):
    """The z-buffer (all triangles' candidate pixels at once, or a few at a time) against one
    pixel at a time: at each pixel centre inside a triangle (barycentric weights >= 0), the
    largest of the triangles' linear nearness there; triangles partly or wholly outside the
    image and degenerate ones included."""
    import relief.core.raster as raster

    if chunk is not None:
        monkeypatch.setattr(raster, "CHUNK_PIXELS", chunk)
    rng = np.random.default_rng(7)
    for _ in range(40):
        vertices = np.column_stack([rng.uniform(-4, 14, 7), rng.uniform(-4, 11, 7), rng.normal(size=7)])
        triangles = rng.integers(0, 7, (int(rng.integers(0, 6)), 3))
        depth, covered = raster.rasterise_depth(vertices, triangles, (8, 11))
        expected = np.full((8, 11), -np.inf)
        for row in range(8):
            for col in range(11):
                for a, b, c in vertices[triangles]:
                    area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
                    if abs(area) < 1e-12:
                        continue
                    wa = ((b[0] - col) * (c[1] - row) - (b[1] - row) * (c[0] - col)) / area
                    wb = ((c[0] - col) * (a[1] - row) - (c[1] - row) * (a[0] - col)) / area
                    if min(wa, wb, 1 - wa - wb) >= -1e-9:
                        expected[row, col] = max(expected[row, col], wa * a[2] + wb * b[2] + (1 - wa - wb) * c[2])
        assert np.array_equal(covered, np.isfinite(expected))
        assert np.allclose(depth, np.where(covered, expected, 0.0), atol=1e-6)


def test_a_crop_repeats_the_edge_pixels_where_it_leaves_the_photo():
    """``relief.canvas._crop`` (a plain slice inside, OpenCV's padding where the square
    overlaps the photo, indexing where it misses it) against clipped indices."""
    from relief.canvas import _crop

    rng = np.random.default_rng(4)
    for _ in range(500):
        rows, cols = (int(v) for v in rng.integers(1, 30, 2))
        channels = int(rng.choice([1, 3, 4]))
        photo = rng.integers(0, 256, (rows, cols, channels)).astype(rng.choice([np.uint8, np.float32, np.float64]))
        size, left, top = int(rng.integers(1, 60)), int(rng.integers(-40, cols + 10)), int(rng.integers(-40, rows + 10))
        r = np.clip(np.arange(top, top + size), 0, rows - 1)
        c = np.clip(np.arange(left, left + size), 0, cols - 1)
        crop = _crop(photo, left, top, size)
        assert crop.dtype == photo.dtype and np.array_equal(crop, photo[r[:, None], c[None, :]])


def test_the_composition_parts_worked_out_beforehand_give_the_same_relief():
    """relief-predict works out the frame factor and the face features (which read no height)
    on a thread beside SNet and hands them to compose: the relief is exactly the one compose
    gives working them out itself, for a bust cut by the frame with a face canvas."""
    from relief.pipeline import CompositionParts, compose, composition_parts
    from relief.predict import PredictConfig

    height = np.zeros((60, 50))
    mask = np.zeros((60, 50), bool)
    mask[5:, 5:45] = True  # cut by the bottom edge
    height[mask] = 1.0 + 0.05 * np.mgrid[:60, :50][0][mask]
    depth, covered, _ = _face()
    canvas = FaceCanvas(np.pad(depth, ((0, 10), (0, 0))).astype(np.float32), np.pad(covered, ((0, 10), (0, 0))),
                        [True])
    faces = [(10.0, 10.0, 40.0, 40.0)]
    config = PredictConfig()
    parts = composition_parts(mask, config, faces, canvas)
    assert parts.cut_by_frame and parts.frame is not None and parts.face is not None
    assert parts.face.max() == pytest.approx(1.0)
    itself, record = compose(height, mask, config, faces, canvas, None)
    given, record_given = compose(height, mask, config, faces, canvas, None, parts=parts)
    assert np.array_equal(itself, given) and record == record_given and record["face_depth_added"]
    none = CompositionParts(None, None, 0.0, False)  # nothing to sink or add: only the faces' emphasis and the level
    assert not np.array_equal(compose(height, mask, config, faces, canvas, None, parts=none)[0], itself)

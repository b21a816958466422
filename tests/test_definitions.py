"""Property tests that pin the definitions everything else builds on: the training target,
shading, the photos' tone mapping, the relief's background, resizing and the edge domain."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.ndimage import binary_dilation

from datagen.tonemap import srgb_uint8, tonemap_photo
from relief.core import edge_domain, height_target, luminance, resize_image, shade, stand_on_background


def _scene(seed=0, size=(40, 30)):
    """Planar depth of a bumpy 'person' 3 m away in front of nothing, and its mask."""
    rng = np.random.default_rng(seed)
    rows, cols = size
    v, u = np.mgrid[0:rows, 0:cols]
    mask = ((u - cols / 2) / (cols * 0.3)) ** 2 + ((v - rows / 2) / (rows * 0.4)) ** 2 < 1
    depth = np.full(size, np.inf, np.float32)
    depth[mask] = (3.0 - 0.2 * np.cos(u / 5.0) * np.sin(v / 7.0) + 0.01 * rng.random(size))[mask]
    return depth, mask.astype(np.uint8)


# -- height_target: the definition of the training target --------------------------------
def test_height_target_is_zero_on_the_background_and_non_negative():
    depth, mask = _scene()
    h = height_target(depth, mask, focal_px=60.0)
    assert h.dtype == np.float32 and h.shape == depth.shape
    assert (h[mask == 0] == 0).all() and (h >= 0).all()
    assert h[mask > 0].min() == 0.0  # the farthest person pixel is the background level


def test_height_target_is_monotone_in_depth():
    depth, mask = _scene(1)
    h = height_target(depth, mask, focal_px=60.0)
    inside = mask > 0
    order = np.argsort(depth[inside])
    assert (np.diff(h[inside][order]) <= 1e-5).all()  # nearer is higher


def test_height_target_scales_with_resampling_and_focal_length():
    depth, mask = _scene(2)
    h = height_target(depth, mask, focal_px=60.0)
    # Resampling by r multiplies the focal length in pixels by r, hence the height.
    np.testing.assert_allclose(height_target(depth, mask, 60.0, scale=2.5), 2.5 * h, rtol=1e-6)
    np.testing.assert_allclose(height_target(depth, mask, 120.0), 2.0 * h, rtol=1e-6)
    # A scene twice as large seen from twice as far makes the same photo, and the same target.
    np.testing.assert_allclose(height_target(depth * 2, mask, 60.0), h, rtol=1e-5)


def test_height_target_ignores_pixels_without_depth_and_empty_masks():
    depth, mask = _scene(3)
    assert not height_target(depth, np.zeros_like(mask), 60.0).any()
    holes = depth.copy()
    holes[tuple(np.argwhere(mask > 0)[:5].T)] = np.inf
    out = height_target(holes, mask, 60.0)
    assert np.isfinite(out).all() and (out[tuple(np.argwhere(mask > 0)[:5].T)] == 0).all()


# -- shade ---------------------------------------------------------------------------------
def test_shade_flat_is_uniform_and_bounded():
    flat = shade(np.zeros((8, 9)), elevation_deg=30.0)
    assert flat.dtype == np.float32 and np.allclose(flat, flat[0, 0])
    assert np.isclose(flat[0, 0], 0.15 + 0.85 * np.sin(np.radians(30.0)), atol=1e-6)
    rough = shade(np.random.default_rng(0).normal(size=(20, 20)) * 10)
    assert rough.min() >= 0.15 - 1e-6 and rough.max() <= 1.0


def test_shade_is_brightest_facing_the_light():
    v, u = np.mgrid[0:32, 0:32]
    ramp_right = u.astype(float)  # rises to the right: faces left (-x)
    lit_from_left = shade(ramp_right, azimuth_deg=270.0, elevation_deg=30.0)
    lit_from_right = shade(ramp_right, azimuth_deg=90.0, elevation_deg=30.0)
    assert lit_from_left.mean() > lit_from_right.mean()
    with pytest.raises(ValueError, match="2-D"):
        shade(np.zeros(5))


@pytest.mark.parametrize("azimuth, lit_side", [(315.0, "upper left"), (0.0, "top"), (90.0, "right"), (180.0, "bottom"),
                                               (270.0, "left")])
def test_a_bump_is_lit_from_where_the_azimuth_says(azimuth, lit_side):
    """Azimuth is clockwise from the picture's top: the bump's slope facing that way is the
    bright one (a raised relief lit from the upper left by default, as people expect)."""
    v, u = np.mgrid[0:65, 0:65]
    bump = 10.0 * np.exp(-((u - 32) ** 2 + (v - 32) ** 2) / (2 * 8.0 ** 2))
    brightness = shade(bump, azimuth_deg=azimuth)
    row, col = {"upper left": (-1, -1), "top": (-1, 0), "right": (0, 1), "bottom": (1, 0), "left": (0, -1)}[lit_side]
    step = 8
    facing = brightness[32 + row * step, 32 + col * step]
    away = brightness[32 - row * step, 32 - col * step]
    assert facing > away + 0.2, (facing, away)
    if azimuth == 315.0:
        assert shade(bump)[24, 24] == facing  # the default


# -- tone mapping of rendered photos ----------------------------------------------------------
def test_tonemap_photo_exposes_the_log_average_to_the_key():
    rng = np.random.default_rng(0)
    linear = rng.uniform(0.05, 4.0, (16, 16, 3))
    dark, bright = tonemap_photo(linear, key=0.09), tonemap_photo(linear, key=0.36)
    assert dark.dtype == np.uint8 and dark.shape == linear.shape
    assert bright.mean() > dark.mean()
    # Exposure-invariant: scaling the scene's light changes nothing once exposed.
    np.testing.assert_array_equal(tonemap_photo(linear * 7.0, key=0.18), tonemap_photo(linear, key=0.18))
    assert tonemap_photo(np.zeros((4, 4, 3))).max() == 0
    assert tonemap_photo(np.full((4, 4, 3), np.nan)).max() == 0  # NaN from a bad pass is black, not a crash


def test_srgb_uint8_endpoints_and_monotone():
    ramp = np.linspace(0, 1, 256)
    encoded = srgb_uint8(ramp)
    assert encoded[0] == 0 and encoded[-1] == 255 and (np.diff(encoded.astype(int)) >= 0).all()
    assert srgb_uint8(np.array([0.18]))[0] == 118  # middle grey in sRGB


def test_luminance_weights_sum_to_one():
    assert np.isclose(luminance(np.ones(3)), 1.0)
    assert (
        luminance(np.array([0.0, 1.0, 0.0]))
        > luminance(np.array([1.0, 0.0, 0.0]))
        > luminance(np.array([0.0, 0.0, 1.0]))
    )
    with pytest.raises(ValueError):
        luminance(np.ones((4, 2)))


# -- stand_on_background ------------------------------------------------------------------------
@given(st.floats(-50, 50), st.integers(0, 1000))
def test_stand_on_background_removes_the_offset_and_keeps_the_background_zero(offset, seed):
    rng = np.random.default_rng(seed)
    mask = np.zeros((24, 20), bool)
    mask[4:20, 5:15] = True
    height = np.where(mask, rng.uniform(0, 5, mask.shape), rng.normal(size=mask.shape) * 100)
    ring = binary_dilation(mask) & ~mask
    height[ring] = height[mask].min() - 1.0  # the predicted steps across the outline
    flat = stand_on_background(height + offset, mask)
    assert (flat[~mask] == 0).all() and (flat >= 0).all()
    np.testing.assert_allclose(flat, stand_on_background(height, mask), atol=1e-6)  # offset-free


def test_stand_on_background_keeps_a_part_lower_than_the_outline():
    # A near person (high) beside a far one (low, down to the background): leveling at the
    # outline's median cut the far one flat; integrating the gradients keeps its shape.
    mask = np.zeros((40, 60), bool)
    mask[5:35, 5:25] = mask[5:35, 30:55] = True
    yy, xx = np.mgrid[:40, :60]
    dome = np.sqrt(np.clip(100 - (yy - 20) ** 2 / 2.25 - (xx - 42) ** 2 / 1.5, 0, None))
    height = np.where(mask, np.where(xx < 28, 20.0 + dome / 4, dome), 0.0) - 7.0  # any offset
    relief = stand_on_background(height, mask)
    far = mask & (xx > 28)
    # The far person's shape survives (leveling at the outline's median kept 70% of it, corr. 0.969).
    assert np.corrcoef(relief[far], dome[far])[0, 1] > 0.999 and (relief[far] > 0).mean() > 0.8
    assert relief[mask & (xx < 28)].min() > relief[far].max() * 0.5  # the near one stands in front
    assert (relief[~mask] == 0).all() and not stand_on_background(height, np.zeros_like(mask)).any()


# -- resize_image and edge_domain ---------------------------------------------------------------
def test_resize_image_keeps_constants_shapes_and_same_size():
    image = np.full((10, 14, 3), 0.25)
    for method in ("box", "bilinear", "bicubic", "lanczos"):
        out = resize_image(image, (7, 5), method=method)
        assert out.shape == (5, 7, 3) and out.dtype == np.float32
        np.testing.assert_allclose(out, 0.25, atol=1e-6)
    ramp = np.arange(12, dtype=np.float64).reshape(3, 4)
    np.testing.assert_array_equal(resize_image(ramp, (4, 3)), ramp.astype(np.float32))
    with pytest.raises(ValueError, match="method"):
        resize_image(ramp, (2, 2), method="nearest-ish")
    with pytest.raises(ValueError, match="at least 1x1"):
        resize_image(ramp, (0, 2))


def test_edge_domain_hand_computed_and_agrees_with_torch():
    torch = pytest.importorskip("torch")
    from relief import torch_ops

    mask = np.zeros((3, 4), bool)
    mask[1, 1] = True
    ex, ey = edge_domain(mask)
    np.testing.assert_array_equal(ex, [[0, 0, 0, 0], [1, 1, 0, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(ey, [[0, 1, 0, 0], [0, 1, 0, 0], [0, 0, 0, 0]])
    random = np.random.default_rng(0).random((2, 1, 9, 7)) > 0.6
    tx, ty = torch_ops.edge_domain(torch.from_numpy(random.astype(np.float32)))
    nx, ny = edge_domain(random)
    np.testing.assert_array_equal(tx.numpy(), nx)
    np.testing.assert_array_equal(ty.numpy(), ny)


# -- relief-eval's structure metrics and global scales ----------------------------------------
def test_structure_metrics_tell_detail_from_a_pillow():
    from scipy.ndimage import gaussian_filter

    from relief.evaluate import bandpass_correlation, dome_height, shaded_ssim

    v, u = np.mgrid[0:96, 0:64]
    mask = ((u - 32) / 24.0) ** 2 + ((v - 48) / 40.0) ** 2 < 1
    pillow = dome_height(mask) * 2.0
    detailed = np.where(mask, pillow + 1.5 * np.sin(u / 2.0) * np.cos(v / 3.0), 0.0)  # folds on the pillow
    assert shaded_ssim(detailed, detailed, mask) == pytest.approx(1.0)
    assert bandpass_correlation(detailed, detailed, mask) == pytest.approx(1.0)
    # Against the detailed reference the pillow misses the folds; a copy with them, blurred a
    # little, keeps them.
    near = gaussian_filter(detailed, 0.5)
    assert bandpass_correlation(near, detailed, mask) > 0.8 > bandpass_correlation(pillow, detailed, mask)
    assert shaded_ssim(near, detailed, mask) > shaded_ssim(pillow, detailed, mask) + 0.2


def test_global_scales_leave_the_scored_scene_out():
    from relief.evaluate import leave_one_out_scales

    terms = {0: {"luminance": [2.0, 1.0], "dome": [1.0, 1.0]}, 1: {"luminance": [6.0, 2.0], "dome": [3.0, 1.0]},
             2: {"luminance": [0.0, 1.0], "dome": [5.0, 1.0]}}
    assert leave_one_out_scales(terms, 0) == {"luminance": 6.0 / 3.0, "dome": 8.0 / 2.0}
    assert leave_one_out_scales(terms, 2) == {"luminance": 8.0 / 3.0, "dome": 4.0 / 2.0}
    assert leave_one_out_scales({7: terms[1]}, 7) == {"luminance": 3.0, "dome": 3.0}  # one scene: its own

"""The body canvas's volumes in a relief (--body-volume): the broad shapes from the fitted
body, the silhouette, the faces and the details the network's."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from relief.core import integrate_poisson_masked
from relief.core.volume import inner_edges, with_body_volume

ROOT = Path(__file__).resolve().parents[1]
PORTRAIT = ROOT / "examples" / "photos" / "grace_hopper.jpg"


def _scene():
    """A flat network height with fine ripples on a disc, and a dome-shaped body canvas on it."""
    yy, xx = np.mgrid[:80, :80].astype(np.float64)
    r2 = (yy - 40) ** 2 + (xx - 40) ** 2
    mask = r2 < 36 ** 2
    ripples = np.where(mask, 5.0 + 0.5 * np.sin(xx * 1.3) * np.sin(yy * 1.1), 0.0)
    dome = np.where(mask, np.sqrt(np.clip(36.0 ** 2 - r2, 0, None)), 0.0)
    return ripples, dome, mask


def test_weight_zero_or_no_body_keeps_the_networks_field_exactly():
    from relief.core import gradient

    height, dome, mask = _scene()
    gx, gy = gradient(height)
    for kwargs in ({"weight": 0.0, "body_covered": mask}, {"weight": 1.0, "body_covered": np.zeros_like(mask)}):
        ox, oy = with_body_volume(height, mask=mask, sigma_px=4.0, alpha=4.0, body_depth=dome, **kwargs)
        assert np.array_equal(ox, gx) and np.array_equal(oy, gy)


def test_the_broad_shape_comes_from_the_body_and_the_details_and_steps_stay():
    from scipy.ndimage import gaussian_filter

    from relief.core import gradient

    height, dome, mask = _scene()
    gx, gy = with_body_volume(height, dome, mask, mask, weight=1.0, sigma_px=4.0, alpha=4.0)
    relief = integrate_poisson_masked(gx, gy, mask)
    # A dome now: the centre well above the rim, where the network's height was flat.
    assert relief[40, 40] - relief[40, 8] > 10.0
    # The ripples survive: the high-passed relief correlates with the network's.
    inside = mask & (gaussian_filter(mask.astype(float), 3) > 0.99)
    high = relief - gaussian_filter(relief, 2.0)
    own = height - gaussian_filter(height, 2.0)
    assert np.corrcoef(high[inside], own[inside])[0, 1] > 0.8
    # The silhouette's steps (edges with one end outside) are the network's.
    ex, ey = inner_edges(mask)
    hx, hy = gradient(height)
    step_x = np.zeros_like(mask)
    step_x[:, :-1] = mask[:, :-1] ^ mask[:, 1:]
    assert np.array_equal(gx[step_x], hx[step_x]) and not ex[step_x].any()


def test_kept_regions_keep_the_networks_field():
    from relief.core import gradient

    height, dome, mask = _scene()
    keep = np.zeros_like(mask)
    keep[30:50, 30:50] = True
    gx, _ = with_body_volume(height, dome, mask, mask, weight=1.0, sigma_px=2.0, alpha=4.0, keep=keep)
    hx, _ = gradient(height)
    centre = np.zeros_like(mask)
    centre[36:44, 36:44] = True  # well inside the kept square
    assert np.allclose(gx[centre], hx[centre], atol=1e-6)
    assert not np.allclose(gx[45:60, 10:20], hx[45:60, 10:20])


def test_relief_predict_rounds_the_portraits_body_only_when_asked(tmp_path):
    pytest.importorskip("mediapipe")
    from scipy.ndimage import gaussian_filter

    from relief.photos import read_photo
    from relief.pipeline import PhotoRunner
    from relief.predict import PredictConfig

    runner = PhotoRunner(PredictConfig())
    plain, flat = runner.relief(PORTRAIT, tmp_path)
    assert plain.composition["body_volume_added"] is False
    runner.config = replace(runner.config, body_volume=1.0)
    rounded, round_ = runner.relief(PORTRAIT, tmp_path)
    assert rounded.composition["body_volume_added"] is True and rounded.composition["body_volume"] == 1.0
    # The broad shape follows the body fitted to the pose more closely (both low-passed over
    # the body's cover, the face left out: it stays the network's).
    instances = np.asarray(Image.open(rounded.instances_file))
    body = runner.poser().canvas(read_photo(PORTRAIT).rgb, instances.astype(np.int64))
    sigma = 0.05 * flat.shape[0]
    region = body.covered & (flat > 0) & (round_ > 0)

    def follows(relief):
        return np.corrcoef(gaussian_filter(relief, sigma)[region], gaussian_filter(body.depth, sigma)[region])[0, 1]

    assert follows(round_) > follows(flat) + 0.05, (follows(flat), follows(round_))

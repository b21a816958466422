"""Outline refinement (relief.core.outline) on hand-made photos with a known outline."""

import numpy as np
import pytest

from relief.core.outline import guided_filter, refine_instances, snap_mask


def _scene(seed=0, scale=1):
    """A person-like blob and a second one on a background, with noise (240 x 320 pixels
    times ``scale``), and their true ids."""
    rng = np.random.default_rng(seed)
    rows, cols = 240 * scale, 320 * scale
    y, x = np.mgrid[:rows, :cols] / float(scale)
    first = ((x - 110) / 60.0) ** 2 + ((y - 130) / 95.0) ** 2 + 0.15 * np.sin(y / 6.0) < 1
    second = ((x - 240) / 45.0) ** 2 + ((y - 120) / 80.0) ** 2 < 1
    truth = np.where(first, 1, np.where(second, 2, 0)).astype(np.uint8)
    photo = np.empty((rows, cols, 3), np.float32)
    photo[:] = (0.35, 0.45, 0.3)
    photo[first] = (0.8, 0.55, 0.45)
    photo[second] = (0.2, 0.25, 0.6)
    photo += rng.normal(0, 0.04, photo.shape).astype(np.float32)
    return np.clip(photo, 0, 1), truth


def _coarse(truth, step=8):
    """A detector's mask: the truth on a grid ``step`` times coarser, upsampled (a staircase)."""
    small = truth[step // 2::step, step // 2::step]
    return np.kron(small, np.ones((step, step), np.uint8))[:truth.shape[0], :truth.shape[1]]


def _outline_error(ids, truth):
    """Pixels on which the two disagree, per true outline pixel (0 = the same outline)."""
    edges = np.abs(np.diff(truth.astype(int), axis=0)).astype(bool).sum() + \
        np.abs(np.diff(truth.astype(int), axis=1)).astype(bool).sum()
    return float((ids != truth).sum()) / edges


def test_the_refined_outline_is_closer_to_the_true_one_than_the_detectors():
    photo, truth = _scene()
    coarse = _coarse(truth)
    refined = refine_instances(photo, coarse, (coarse > 0).astype(np.float32))
    assert refined.shape == truth.shape
    before, after = _outline_error(coarse, truth), _outline_error(refined, truth)
    assert after < 0.5 * before, (before, after)
    # Each person keeps its id.
    for k in (1, 2):
        assert ((refined == k) & (truth == k)).sum() > 0.95 * (truth == k).sum()


def test_refinement_at_a_larger_size_gives_a_smooth_outline_at_that_size():
    big, truth = _scene(scale=6)  # 1440 x 1920, refined at 1024 px
    coarse = _coarse(truth, 48)[::6, ::6]  # a detector's 40 x 53 grid, given at 240 x 320
    refined = refine_instances(big, coarse, (coarse > 0).astype(np.float32))
    assert refined.shape == big.shape[:2]
    assert _outline_error(refined, truth) < 0.5 * _outline_error(_coarse(truth, 48), truth)
    # Where the outline crosses a row it moves by a few pixels from row to row, never by a
    # detector cell (8 x 6 = 48 px here).
    rows = np.flatnonzero((refined == 1).any(axis=1))
    rows = rows[len(rows) // 4: -len(rows) // 4]  # the steep sides, where a staircase would show
    left = np.array([np.flatnonzero(refined[r] == 1)[0] for r in rows])
    assert np.abs(np.diff(left)).max() < 12


def test_the_guided_filter_keeps_a_mask_on_a_flat_photo():
    mask = np.zeros((50, 50), np.float32)
    mask[10:40, 10:40] = 1
    flat = np.full((50, 50, 3), 0.5, np.float32)
    # No photo edge to follow: the result is the mask's local mean, and thresholding it keeps
    # the square (its corners rounded).
    out = guided_filter(flat, mask, 4)
    assert ((out > 0.5) == (mask > 0.5)).mean() > 0.97
    assert snap_mask(flat, mask, 4).shape == mask.shape


@pytest.mark.parametrize("subsample", [1, 2])
def test_the_fast_guided_filter_follows_the_plain_one(subsample):
    photo, truth = _scene(1)
    soft = (_coarse(truth) > 0).astype(np.float32)
    plain = guided_filter(photo, soft, 8)
    fast = guided_filter(photo, soft, 8, subsample=subsample)
    assert np.mean(np.abs(plain - fast)) < 0.03

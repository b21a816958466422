"""Poisson integration: exact recovery, least-squares optimality, masked background."""

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from relief.core import gradient, integrate_poisson, integrate_poisson_masked, relief_from_height


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 40), st.integers(2, 40), st.integers(0, 2**32 - 1))
def test_integrating_a_gradient_returns_the_field_up_to_a_constant(rows, cols, seed):
    h = np.random.default_rng(seed).normal(size=(rows, cols)) * 10
    out = integrate_poisson(*gradient(h))
    np.testing.assert_allclose(out - out.mean(), h - h.mean(), atol=1e-10)


def test_float32_stays_float32_and_is_accurate():
    h = np.random.default_rng(1).normal(size=(256, 192)).astype(np.float32)
    out = integrate_poisson(*gradient(h))
    assert out.dtype == np.float32
    np.testing.assert_allclose(out - out.mean(), h - h.mean(), atol=2e-3)


def _edge_matrices(rows, cols):
    """Sparse forward-difference operators matching relief.core.gradient (rows: edges)."""
    dx = scipy.sparse.diags([-1.0, 1.0], [0, 1], shape=(cols - 1, cols))
    dy = scipy.sparse.diags([-1.0, 1.0], [0, 1], shape=(rows - 1, rows))
    gx = scipy.sparse.kron(scipy.sparse.eye(rows), dx)
    gy = scipy.sparse.kron(dy, scipy.sparse.eye(cols))
    return gx.tocsr(), gy.tocsr()


def test_non_integrable_field_gives_the_least_squares_solution():
    rows, cols = 9, 13
    rng = np.random.default_rng(2)
    gx, gy = rng.normal(size=(2, rows, cols))
    gx[:, -1] = 0
    gy[-1] = 0
    out = integrate_poisson(gx, gy)
    ax, ay = _edge_matrices(rows, cols)
    a = scipy.sparse.vstack([ax, ay, np.ones((1, rows * cols))]).tocsr()  # last row: zero mean
    b = np.concatenate([gx[:, :-1].ravel(), gy[:-1].ravel(), [0.0]])
    reference = scipy.sparse.linalg.lsqr(a, b, atol=1e-14, btol=1e-14)[0].reshape(rows, cols)
    np.testing.assert_allclose(out, reference, atol=1e-8)


def _direct_masked_solve(gx, gy, mask):
    """Least squares over the edges touching the mask, unknowns inside only (a sparse solve)."""
    rows, cols = mask.shape
    ax, ay = _edge_matrices(rows, cols)
    touch_x = (mask[:, :-1] | mask[:, 1:]).ravel()
    touch_y = (mask[:-1] | mask[1:]).ravel()
    a = scipy.sparse.vstack([ax[touch_x], ay[touch_y]]).tocsc()[:, mask.ravel()]
    b = np.concatenate([gx[:, :-1].ravel()[touch_x], gy[:-1].ravel()[touch_y]])
    return scipy.sparse.linalg.spsolve((a.T @ a).tocsc(), a.T @ b)


def test_masked_integration_matches_a_direct_sparse_solve():
    rows, cols = 24, 30
    yy, xx = np.mgrid[0:rows, 0:cols]
    mask = (yy - 12) ** 2 / 80 + (xx - 15) ** 2 / 120 < 1
    rng = np.random.default_rng(3)
    gx, gy = rng.normal(size=(2, rows, cols))
    out = integrate_poisson_masked(gx, gy, mask, rtol=1e-12)
    assert (out[~mask] == 0).all()
    np.testing.assert_allclose(out[mask], _direct_masked_solve(gx, gy, mask), atol=1e-7)


def test_a_float32_solve_is_as_close_to_the_direct_solve_as_its_tolerance():
    rows, cols = 96, 80
    yy, xx = np.mgrid[0:rows, 0:cols]
    mask = (yy - 48) ** 2 / 1600 + (xx - 40) ** 2 / 900 < 1
    height = np.where(mask, 30.0 * np.sin(yy / 9.0) * np.cos(xx / 7.0) + 40.0, 0.0)  # a person-like bump
    gx, gy = gradient(height)
    direct = _direct_masked_solve(gx, gy, mask)
    out = integrate_poisson_masked(gx, gy, mask, rtol=1e-5, dtype=np.float32)
    assert out.dtype == np.float64 and (out[~mask] == 0).all()
    assert np.abs(out[mask] - direct).max() < 1e-4 * np.abs(direct).max()
    with pytest.raises(ValueError, match="float32"):
        integrate_poisson_masked(gx, gy, mask, rtol=1e-7, dtype=np.float32)


def test_a_mask_of_several_parts_is_solved_part_by_part_as_one_solve_would():
    # Parts solved on their own boxes: one cut by the border, one in the middle on a prime-sized box,
    # two touching only at a corner (they share no edge), a single pixel.
    rows, cols = 61, 53
    mask = np.zeros((rows, cols), bool)
    mask[0:20, 0:13] = True
    mask[25:48, 20:43] = True
    mask[30:35, 28:33] = False  # a hole held at zero
    mask[50:55, 5:10] = True
    mask[55:59, 10:14] = True
    mask[10, 40] = True
    rng = np.random.default_rng(4)
    gx, gy = rng.normal(size=(2, rows, cols))
    out = integrate_poisson_masked(gx, gy, mask, rtol=1e-12)
    assert (out[~mask] == 0).all()
    np.testing.assert_allclose(out[mask], _direct_masked_solve(gx, gy, mask), atol=1e-7)


def test_relief_of_a_step_is_compressed_and_background_flat():
    h = np.zeros((64, 64))
    h[20:44, 20:44] = 200.0  # a box 200 pixel units in front of a plane
    relief = relief_from_height(h, alpha=4.0)
    inside = relief[28:36, 28:36].mean()
    background = np.concatenate([relief[:10].ravel(), relief[-10:].ravel()])
    assert 0.2 < inside - background.mean() < 2.0  # from 200 down to about one pixel unit
    assert background.std() < 0.05 * (inside - background.mean())


def test_relief_with_mask_is_exactly_zero_outside():
    h = np.zeros((40, 50))
    h[10:30, 15:35] = 50 + np.linspace(0, 3, 20)[None, :]
    mask = h > 0
    relief = relief_from_height(h, alpha=4.0, mask=mask)
    assert (relief[~mask] == 0).all()
    assert relief[mask].min() > 0


def test_empty_mask_is_refused():
    with pytest.raises(ValueError, match="empty"):
        relief_from_height(np.ones((8, 8)), alpha=2.0, mask=np.zeros((8, 8), bool))

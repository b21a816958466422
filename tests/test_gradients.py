"""Properties of S, Phi1, Phi2, the gradient and the divergence (numpy)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from relief.core import divergence, gradient, phi1, phi2, sigmoid_variant

alphas = st.floats(0.05, 50.0)
values = st.floats(-1e3, 1e3)


@given(values, alphas)
def test_sigmoid_variant_is_odd_and_bounded(x, alpha):
    assert sigmoid_variant(-x, alpha) == pytest.approx(-sigmoid_variant(x, alpha), abs=1e-15)
    assert abs(sigmoid_variant(x, alpha)) <= 1.0


@given(values, values, alphas)
def test_sigmoid_variant_is_monotone(a, b, alpha):
    lo, hi = sorted((a, b))
    assert sigmoid_variant(lo, alpha) <= sigmoid_variant(hi, alpha)


def test_sigmoid_variant_matches_the_paper_formula():
    x = np.linspace(-5, 5, 101)
    paper = (1 - np.exp(-2.5 * x)) / (1 + np.exp(-2.5 * x))
    np.testing.assert_allclose(sigmoid_variant(x, 2.5), paper, atol=1e-14)
    # (S(x, 1) + 1) / 2 is the logistic sigmoid, as the paper notes.
    np.testing.assert_allclose((sigmoid_variant(x, 1.0) + 1) / 2, 1 / (1 + np.exp(-x)), atol=1e-14)


@given(arrays(np.float64, (2, 5, 7), elements=values), alphas)
def test_phi1_is_odd_bounded_and_keeps_direction(g, alpha):
    gx, gy = phi1(g[0], g[1], alpha)
    nx, ny = phi1(-g[0], -g[1], alpha)
    np.testing.assert_allclose(nx, -gx, atol=1e-15)
    np.testing.assert_allclose(ny, -gy, atol=1e-15)
    magnitude = np.hypot(gx, gy)
    assert (magnitude <= 1.0 + 1e-12).all()  # < 1 exactly; tanh rounds to 1 for large slopes
    # Direction kept: the cross product with the input vanishes, the dot product is >= 0.
    np.testing.assert_allclose(gx * g[1] - gy * g[0], 0.0, atol=1e-9)
    assert (gx * g[0] + gy * g[1] >= 0).all()


def test_phi1_magnitude_is_monotone_and_saturates():
    m = np.linspace(0, 40, 4001)
    out = phi1(m, np.zeros_like(m), 3.0)[0]
    assert (np.diff(out) >= -1e-15).all()  # (tanh(a m / 2) / m) * m rounds at 1e-16
    assert (np.diff(out[m < 8]) > 0).all()  # strictly, until float64 saturates  # strictly, until float64 saturates
    assert out[-1] == pytest.approx(1.0, abs=1e-12)
    # Small slopes are scaled by alpha / 2, large ones end at (or, in exact arithmetic,
    # just below) 1: a 100-unit step becomes a one-unit step.
    assert phi1(np.array([1e-4]), np.array([0.0]), 3.0)[0][0] == pytest.approx(1.5e-4, rel=1e-6)
    assert phi1(np.array([100.0]), np.array([0.0]), 3.0)[0][0] == pytest.approx(1.0, abs=1e-12)


def test_phi2_passes_a_middle_band_and_suppresses_both_ends():
    m = np.concatenate([[0.0], np.logspace(-4, 3, 2000)])
    out = phi2(m, np.zeros_like(m), 1.0, 8.0)[0]
    peak = np.argmax(out)
    assert 0.05 < m[peak] < 2.0
    assert out[peak] > 0.5
    assert out[0] == 0.0 and out[1] < 1e-3 * out[peak]
    assert out[-1] < 1e-12
    # Monotonic on both sides, up to rounding: far out both S terms are 1 to the last bit,
    # and numpy's vectorised tanh leaves a 1e-32 wobble there on some processors.
    assert (np.diff(out[: peak + 1]) >= -1e-15).all() and (np.diff(out[peak:]) <= 1e-15).all()
    nx, _ = phi2(-m, np.zeros_like(m), 1.0, 8.0)
    np.testing.assert_allclose(nx, -out, atol=1e-15)


def test_phi_rejects_bad_parameters():
    with pytest.raises(ValueError, match="alpha1 < alpha2"):
        phi2(np.ones(2), np.ones(2), 3.0, 1.0)
    with pytest.raises(ValueError, match="positive"):
        phi1(np.ones(2), np.ones(2), -1.0)


def test_gradient_hand_computed_case():
    h = np.array([[0.0, 1.0, 4.0], [2.0, 2.0, 2.0]])
    gx, gy = gradient(h)
    np.testing.assert_array_equal(gx, [[1.0, 3.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(gy, [[2.0, 1.0, -2.0], [0.0, 0.0, 0.0]])


def test_ramp_gives_constant_gradient_and_zero_laplacian_inside():
    h = np.add.outer(np.arange(6) * 2.0, np.arange(9) * 0.5)
    gx, gy = gradient(h)
    np.testing.assert_array_equal(gx[:, :-1], 0.5)
    np.testing.assert_array_equal(gy[:-1], 2.0)
    lap = divergence(gx, gy)
    np.testing.assert_allclose(lap[1:-1, 1:-1], 0.0, atol=1e-12)


@settings(max_examples=50)
@given(st.integers(2, 12), st.integers(2, 12), st.integers(0, 2**32 - 1))
def test_divergence_is_negative_adjoint_of_gradient(rows, cols, seed):
    rng = np.random.default_rng(seed)
    h = rng.normal(size=(rows, cols))
    g = rng.normal(size=(2, rows, cols))  # arbitrary, including the unused last column/row
    gx, gy = gradient(h)
    lhs = np.sum(gx * g[0] + gy * g[1])
    rhs = -np.sum(h * divergence(g[0], g[1]))
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)


def test_dtypes_survive():
    h = np.ones((4, 4), np.float32)
    assert gradient(h)[0].dtype == np.float32
    assert divergence(*gradient(h)).dtype == np.float32
    assert phi1(*gradient(h), 2.0)[0].dtype == np.float32

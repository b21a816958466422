"""The torch twins, one operator per test: shapes checked up front, agreement with numpy,
float64 gradcheck, and the shared boundary convention."""

import numpy as np
import pytest
import torch

from relief import core
from relief import torch_ops as T


@pytest.fixture
def field():
    rng = np.random.default_rng(7)
    return rng.normal(size=(3, 2, 17, 23)) * 3


def _pair(shape=(1, 6, 7), seed=1):
    gen = torch.Generator().manual_seed(seed)
    return tuple(torch.randn(*shape, dtype=torch.float64, generator=gen, requires_grad=True) for _ in range(2))


def test_sigmoid_variant(field):
    x = field[:, 0]
    np.testing.assert_allclose(
        T.sigmoid_variant(torch.from_numpy(x), 2.0).numpy(), core.sigmoid_variant(x, 2.0), atol=1e-14
    )
    a, _ = _pair()
    assert torch.autograd.gradcheck(lambda v: T.sigmoid_variant(v, 1.5), (a,))
    with pytest.raises(ValueError, match="alpha"):
        T.sigmoid_variant(torch.zeros(3), 0.0)


def test_phi1(field):
    gx, gy = field[:, 0], field[:, 1]
    for ours, theirs in zip(T.phi1(torch.from_numpy(gx), torch.from_numpy(gy), 3.0), core.phi1(gx, gy, 3.0)):
        assert ours.shape == gx.shape
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    assert torch.autograd.gradcheck(lambda a, b: T.phi1(a, b, 2.5), _pair())
    with pytest.raises(ValueError, match="shape"):
        T.phi1(torch.zeros(4, 5), torch.zeros(5, 4), 1.0)


def test_phi2(field):
    gx, gy = field[:, 0], field[:, 1]
    for ours, theirs in zip(T.phi2(torch.from_numpy(gx), torch.from_numpy(gy), 1.0, 6.0), core.phi2(gx, gy, 1.0, 6.0)):
        assert ours.shape == gx.shape
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    assert torch.autograd.gradcheck(lambda a, b: T.phi2(a, b, 1.0, 5.0), _pair())
    with pytest.raises(ValueError, match="alpha1 < alpha2"):
        T.phi2(torch.zeros(4, 5), torch.zeros(4, 5), 3.0, 2.0)


def test_phi_gradient_is_finite_at_zero():
    g = torch.zeros(4, dtype=torch.float64, requires_grad=True)
    out = T.phi1(g, torch.zeros_like(g), 3.0)[0].sum() + T.phi2(g, torch.zeros_like(g), 1.0, 3.0)[0].sum()
    out.backward()
    assert torch.isfinite(g.grad).all()
    assert torch.allclose(g.grad, torch.full_like(g, 1.5 + 1.0))  # alpha / 2 + (alpha2 - alpha1) / 2


def test_gradient(field):
    h = field[:, 0]
    for ours, theirs in zip(T.gradient(torch.from_numpy(h)), core.gradient(h)):
        assert ours.shape == h.shape
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    gx, gy = T.gradient(torch.arange(12.0).reshape(3, 4))  # a ramp: 1 along x, 4 along y, 0 on the far edge
    assert (gx[:, :-1] == 1).all() and (gx[:, -1] == 0).all() and (gy[:-1] == 4).all() and (gy[-1] == 0).all()
    a, _ = _pair()
    assert torch.autograd.gradcheck(lambda x: T.gradient(x), (a,))
    with pytest.raises(ValueError, match=r"\(\.\.\., H, W\)"):
        T.gradient(torch.zeros(5))


def test_divergence(field):
    gx, gy = field[:, 0], field[:, 1]
    ours = T.divergence(torch.from_numpy(gx), torch.from_numpy(gy))
    assert ours.shape == gx.shape
    np.testing.assert_allclose(ours.numpy(), core.divergence(gx, gy), atol=1e-14)
    # The negative adjoint of the gradient: <grad h, g> = -<h, div g>.
    h = torch.from_numpy(field[0, 0])
    hx, hy = T.gradient(h)
    g0, g1 = torch.from_numpy(gx[0]), torch.from_numpy(gy[0])
    assert torch.isclose((hx * g0 + hy * g1).sum(), -(h * T.divergence(g0, g1)).sum())
    assert torch.autograd.gradcheck(T.divergence, _pair())
    with pytest.raises(ValueError, match="one shape"):
        T.divergence(torch.zeros(4, 5), torch.zeros(4, 6))


def test_edge_domain():
    mask = torch.zeros(3, 4)
    mask[1, 1] = 1.0
    ex, ey = T.edge_domain(mask)
    assert ex.dtype == torch.bool and ex.shape == mask.shape
    assert ex.nonzero().tolist() == [[1, 0], [1, 1]] and ey.nonzero().tolist() == [[0, 1], [1, 1]]
    with pytest.raises(ValueError, match=r"\(\.\.\., H, W\)"):
        T.edge_domain(torch.zeros(4))


def test_integrate_poisson(field):
    gx, gy = field[0, 0], field[0, 1]
    ours = T.integrate_poisson(torch.from_numpy(gx), torch.from_numpy(gy))
    assert ours.shape == gx.shape
    np.testing.assert_allclose(ours.numpy(), core.integrate_poisson(gx, gy), atol=1e-10)
    h = torch.from_numpy(field[:, 0])  # batched: recovers the field up to its mean
    out = T.integrate_poisson(*T.gradient(h))
    np.testing.assert_allclose((out - out.mean((-2, -1), keepdim=True)).numpy(),
                               (h - h.mean((-2, -1), keepdim=True)).numpy(), atol=1e-10)
    assert torch.autograd.gradcheck(T.integrate_poisson, _pair())
    single = torch.randn(2, 1, 64, 48, generator=torch.Generator().manual_seed(0))  # float32 stays float32
    out = T.integrate_poisson(*T.gradient(single))
    assert out.dtype == torch.float32 and torch.allclose(out - out.mean((-2, -1), keepdim=True),
                                                         single - single.mean((-2, -1), keepdim=True), atol=1e-4)
    with pytest.raises(ValueError, match="one shape"):
        T.integrate_poisson(torch.zeros(4, 5), torch.zeros(5, 4))


@pytest.mark.parametrize("call", [lambda a: T.gradient(a), lambda a: T.divergence(a, a), lambda a: T.edge_domain(a),
                                  lambda a: T.sigmoid_variant(a, 1.0), lambda a: T.phi1(a, a, 1.0)])
def test_the_twins_refuse_numpy_arrays_on_entry(call):
    with pytest.raises(TypeError, match="torch.Tensor"):
        call(np.zeros((3, 3)))

"""The torch twins agree with numpy, are differentiable, and share the boundary convention."""

import numpy as np
import pytest
import torch

from relief import core
from relief import torch_ops as T


@pytest.fixture
def field():
    rng = np.random.default_rng(7)
    return rng.normal(size=(3, 2, 17, 23)) * 3


def test_operators_agree_with_numpy(field):
    h = field[:, 0]
    th = torch.from_numpy(h)
    for ours, theirs in zip(T.gradient(th), core.gradient(h)):
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    gx, gy = field[:, 0], field[:, 1]
    tgx, tgy = torch.from_numpy(gx), torch.from_numpy(gy)
    np.testing.assert_allclose(T.divergence(tgx, tgy).numpy(), core.divergence(gx, gy), atol=1e-14)
    for ours, theirs in zip(T.phi1(tgx, tgy, 3.0), core.phi1(gx, gy, 3.0)):
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    for ours, theirs in zip(T.phi2(tgx, tgy, 1.0, 6.0), core.phi2(gx, gy, 1.0, 6.0)):
        np.testing.assert_allclose(ours.numpy(), theirs, atol=1e-14)
    np.testing.assert_allclose(T.sigmoid_variant(tgx, 2.0).numpy(), core.sigmoid_variant(gx, 2.0), atol=1e-14)


def test_poisson_agrees_with_numpy_and_recovers_the_field(field):
    gx, gy = field[0, 0], field[0, 1]
    ours = T.integrate_poisson(torch.from_numpy(gx), torch.from_numpy(gy)).numpy()
    np.testing.assert_allclose(ours, core.integrate_poisson(gx, gy), atol=1e-10)
    h = torch.from_numpy(field[:, 0])  # batched
    out = T.integrate_poisson(*T.gradient(h))
    np.testing.assert_allclose((out - out.mean((-2, -1), keepdim=True)).numpy(),
                               (h - h.mean((-2, -1), keepdim=True)).numpy(), atol=1e-10)


def test_float32_on_the_torch_side():
    h = torch.randn(2, 1, 64, 48, generator=torch.Generator().manual_seed(0))
    out = T.integrate_poisson(*T.gradient(h))
    assert out.dtype == torch.float32 and out.shape == h.shape
    assert torch.allclose(out - out.mean((-2, -1), keepdim=True), h - h.mean((-2, -1), keepdim=True), atol=1e-4)


def test_gradcheck():
    gen = torch.Generator().manual_seed(1)
    h = torch.randn(1, 6, 7, dtype=torch.float64, generator=gen, requires_grad=True)
    gx = torch.randn(1, 6, 7, dtype=torch.float64, generator=gen, requires_grad=True)
    gy = torch.randn(1, 6, 7, dtype=torch.float64, generator=gen, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: T.gradient(x), (h,))
    assert torch.autograd.gradcheck(T.divergence, (gx, gy))
    assert torch.autograd.gradcheck(lambda a, b: T.phi1(a, b, 2.5), (gx, gy))
    assert torch.autograd.gradcheck(lambda a, b: T.phi2(a, b, 1.0, 5.0), (gx, gy))
    assert torch.autograd.gradcheck(T.integrate_poisson, (gx, gy))


def test_phi_gradient_is_finite_at_zero():
    g = torch.zeros(4, dtype=torch.float64, requires_grad=True)
    out = T.phi1(g, torch.zeros_like(g), 3.0)[0].sum() + T.phi2(g, torch.zeros_like(g), 1.0, 3.0)[0].sum()
    out.backward()
    assert torch.isfinite(g.grad).all()
    assert torch.allclose(g.grad, torch.full_like(g, 1.5 + 1.0))  # alpha / 2 + (alpha2 - alpha1) / 2

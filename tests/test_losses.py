"""The gradient-domain losses against float64 numpy references, and their zeros."""

import numpy as np
import pytest
import torch

from relief.core import divergence, gradient, integrate_poisson, phi1, phi2
from train.losses import LossParams, loss_detail, loss_l1, loss_l2, loss_normal

P = LossParams(alpha=3.0, alpha1=1.5, alpha2=9.0, eta=0.7)


def _case(seed=0, size=(13, 17)):
    rng = np.random.default_rng(seed)
    height = rng.normal(size=size) * 4
    mask = np.zeros(size, bool)
    mask[3:10, 4:14] = True
    pred = rng.normal(size=size) * 4
    return height, mask, pred


def _t(a):
    return torch.from_numpy(np.asarray(a, np.float64))[None, None]


def _domain(mask):
    ex = np.zeros_like(mask)
    ey = np.zeros_like(mask)
    ex[:, :-1] = mask[:, :-1] | mask[:, 1:]
    ey[:-1] = mask[:-1] | mask[1:]
    return ex, ey


def test_losses_match_numpy_references():
    height, mask, pred = _case()
    gx, gy = phi1(*gradient(height), P.alpha)
    px, py = gradient(pred)
    ex, ey = _domain(mask)
    n = (ex | ey).sum()
    l2 = (((px - gx) ** 2) * ex + ((py - gy) ** 2) * ey).sum() / n
    l1 = (np.abs(px - gx) * ex + np.abs(py - gy) * ey).sum() / n
    gx0, gy0, px0, py0 = gx * ex, gy * ey, px * ex, py * ey
    target_n = np.stack([-gx0, -gy0, np.full_like(gx0, P.eta)]) / np.sqrt(gx0**2 + gy0**2 + P.eta**2)
    pred_n = np.stack([-px0, -py0, np.full_like(px0, P.eta)]) / np.sqrt(px0**2 + py0**2 + P.eta**2)
    ln = 1 - ((target_n * pred_n).sum(0) * (ex | ey)).sum() / n
    detail = divergence(*phi2(*gradient(height), P.alpha1, P.alpha2))
    ld = (((pred - detail) ** 2) * mask).sum() / mask.sum()
    args = (_t(pred), _t(height), _t(mask), P)
    assert float(loss_l2(*args)) == pytest.approx(l2, rel=1e-12)
    assert float(loss_l1(*args)) == pytest.approx(l1, rel=1e-12)
    assert float(loss_normal(*args)) == pytest.approx(ln, rel=1e-12)
    assert float(loss_detail(*args)) == pytest.approx(ld, rel=1e-12)


def test_losses_vanish_on_the_reconstructed_target_and_not_elsewhere():
    # A height varying along x only: Phi1 of its gradient is integrable, so the
    # reconstruction's gradient is exactly the target g.
    x = np.linspace(0, 6, 23)
    height = np.tile(np.where(x > 3, 40.0, 0.0) + np.sin(x) * 3, (11, 1))
    mask = np.zeros(height.shape, bool)
    mask[2:9, 3:20] = True
    target = integrate_poisson(*phi1(*gradient(height), P.alpha))
    for loss in (loss_l2, loss_l1, loss_normal):
        assert float(loss(_t(target), _t(height), _t(mask), P)) == pytest.approx(0.0, abs=1e-12)
        assert (
            float(loss(_t(target + np.random.default_rng(1).normal(size=target.shape)), _t(height), _t(mask), P)) > 1e-3
        )
    detail = divergence(*phi2(*gradient(height), P.alpha1, P.alpha2))
    assert float(loss_detail(_t(detail), _t(height), _t(mask), P)) == pytest.approx(0.0, abs=1e-24)
    assert float(loss_detail(_t(detail + 0.1), _t(height), _t(mask), P)) == pytest.approx(0.01)


def test_losses_are_differentiable():
    height, mask, pred = _case(2, (6, 7))
    p = _t(pred).requires_grad_(True)
    for loss in (loss_l2, loss_normal, loss_detail):
        assert torch.autograd.gradcheck(lambda q: loss(q, _t(height), _t(mask), P), (p,))

"""The paper's gradient-domain losses (torch), on the masked domain.

The domain Omega is every forward-difference edge with at least one end on a person (so the
silhouette steps are part of it, compressed by Phi1) -- :func:`relief.torch_ops.edge_domain`. N is its size.
Tensors are ``(B, 1, H, W)``; heights are in pixel units (see :mod:`relief.core.targets`).

- ``L2s = 1/N sum ||grad h_s - g||^2``, ``L1s = 1/N sum ||grad h_s - g||_1`` with
  ``g = Phi1(grad h, alpha)``.
- ``Ln = 1 - 1/N sum <n_s, n>``, normals ``n = (-g, eta) / ||(-g, eta)||`` and ``n_s`` the
  same from ``grad h_s``.
- ``Ld = 1/N sum (h_d - div Phi2(grad h, alpha1, alpha2))^2`` over the mask's pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from relief import torch_ops as T
from relief.settings import SettingError, check, setting, settings


@dataclass(frozen=True)
class LossParams:
    """The constants of the losses; defaults chosen on reconstructed targets (docs/training.md).

    Attributes:
        alpha: Phi1's strength for the structure target.
        alpha1, alpha2: Phi2's band for the detail target (alpha1 < alpha2).
        eta: the normal's z component, setting how steep the normals of the normal loss are.
    """

    alpha: float = setting(4.0, kind="float", low=0, low_open=True, help="Phi1's strength (structure target).")
    alpha1: float = setting(2.0, kind="float", low=0, low_open=True, help="Phi2's lower band edge (detail target).")
    alpha2: float = setting(12.0, kind="float", low=0, low_open=True, help="Phi2's upper band edge (above --alpha1).")
    eta: float = setting(1.0, kind="float", low=0, low_open=True,
                         help="The normal loss' z component (steepness of its normals).")

    def __post_init__(self):
        check(self)
        if not self.alpha1 < self.alpha2:
            alpha1 = next(s for s in settings(self) if s.name == "alpha1")
            raise SettingError(alpha1, f"must be below alpha2 ({self.alpha2:g})", self.alpha1)


def structure_target(height: torch.Tensor, params: LossParams) -> tuple[torch.Tensor, torch.Tensor]:
    """``g = Phi1(grad h, alpha)`` as ``(gx, gy)``."""
    return T.phi1(*T.gradient(height), params.alpha)


def detail_target(height: torch.Tensor, params: LossParams) -> torch.Tensor:
    """``div Phi2(grad h, alpha1, alpha2)``."""
    return T.divergence(*T.phi2(*T.gradient(height), params.alpha1, params.alpha2))


def loss_l2(pred: torch.Tensor, height: torch.Tensor, mask: torch.Tensor, params: LossParams) -> torch.Tensor:
    gx, gy = structure_target(height, params)
    px, py = T.gradient(pred)
    ex, ey = T.edge_domain(mask)
    error = ((px - gx) ** 2) * ex + ((py - gy) ** 2) * ey
    return error.sum() / _count(ex | ey)


def loss_l1(pred: torch.Tensor, height: torch.Tensor, mask: torch.Tensor, params: LossParams) -> torch.Tensor:
    gx, gy = structure_target(height, params)
    px, py = T.gradient(pred)
    ex, ey = T.edge_domain(mask)
    error = (px - gx).abs() * ex + (py - gy).abs() * ey
    return error.sum() / _count(ex | ey)


def loss_normal(pred: torch.Tensor, height: torch.Tensor, mask: torch.Tensor, params: LossParams) -> torch.Tensor:
    gx, gy = structure_target(height, params)
    px, py = T.gradient(pred)
    ex, ey = T.edge_domain(mask)
    domain = ex | ey
    # Where an edge is outside Omega in one direction its gradient is not constrained: use 0.
    gx, gy, px, py = gx * ex, gy * ey, px * ex, py * ey
    dot = (gx * px + gy * py + params.eta**2) / (
        torch.sqrt(gx**2 + gy**2 + params.eta**2) * torch.sqrt(px**2 + py**2 + params.eta**2))
    return 1.0 - (dot * domain).sum() / _count(domain)


def loss_detail(pred: torch.Tensor, height: torch.Tensor, mask: torch.Tensor, params: LossParams) -> torch.Tensor:
    target = detail_target(height, params)
    inside = mask > 0.5
    return (((pred - target) ** 2) * inside).sum() / _count(inside)


LOSSES = {"l2": loss_l2, "l1": loss_l1, "normal": loss_normal, "detail": loss_detail}


def _count(domain: torch.Tensor) -> torch.Tensor:
    return domain.sum().clamp_min(1)

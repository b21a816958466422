"""Differentiable torch twins of :mod:`relief.core`'s gradient-domain operators.

Same formulas and the same boundary convention as the numpy versions (see
:mod:`relief.core.gradients`): tensors of shape ``(..., H, W)``, forward differences with
a zero far edge, divergence the negative adjoint. Everything here is differentiable, so
training losses are built from these functions.
"""

from __future__ import annotations

import math

import torch


def sigmoid_variant(x: torch.Tensor, alpha: float) -> torch.Tensor:
    """``S(x, a) = (1 - exp(-a x)) / (1 + exp(-a x)) = tanh(a x / 2)``, elementwise; any shape.

    >>> sigmoid_variant(torch.tensor([0.0, 1.0]), 2.0).round(decimals=4)
    tensor([0.0000, 0.7616])
    """
    _check_tensors(x)
    _check_alpha(alpha, "alpha")
    return torch.tanh(0.5 * alpha * x)


def phi1(gx: torch.Tensor, gy: torch.Tensor, alpha: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Magnitude ``S(|g|, alpha)``, direction kept; ``(..., H, W)`` twice in and out.

    See :func:`relief.core.gradients.phi1`; ``gx`` and ``gy`` must have one shape.

    >>> gx, gy = phi1(torch.tensor([[3.0]]), torch.tensor([[4.0]]), 1.0)
    >>> round(float(torch.hypot(gx, gy)), 4), round(float(gy / gx), 4)  # S(5, 1), same direction
    (0.9866, 1.3333)
    """
    _check_alpha(alpha, "alpha")
    gain = _gain(gx, gy, lambda m: torch.tanh(0.5 * alpha * m), 0.5 * alpha)
    return gain * gx, gain * gy


def phi2(gx: torch.Tensor, gy: torch.Tensor, alpha1: float, alpha2: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Magnitude ``S(|g|, alpha2) - S(|g|, alpha1)``; ``(..., H, W)`` twice in and out.

    See :func:`relief.core.gradients.phi2`; needs ``alpha1 < alpha2`` and one shape.

    >>> gx, gy = phi2(torch.tensor([[3.0]]), torch.tensor([[4.0]]), 1.0, 2.0)
    >>> round(float(torch.hypot(gx, gy)), 4)  # S(5, 2) - S(5, 1): large slopes all but vanish
    0.0133
    """
    _check_alpha(alpha1, "alpha1")
    _check_alpha(alpha2, "alpha2")
    if not alpha1 < alpha2:
        raise ValueError(f"phi2 needs alpha1 < alpha2, got alpha1={alpha1}, alpha2={alpha2}")
    gain = _gain(
        gx,
        gy,
        lambda m: torch.tanh(0.5 * alpha2 * m) - torch.tanh(0.5 * alpha1 * m),
        0.5 * (alpha2 - alpha1),
    )
    return gain * gx, gain * gy


def gradient(h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Forward-difference gradient of ``(..., H, W)``; last column of gx, last row of gy are 0.

    >>> gx, gy = gradient(torch.tensor([[0.0, 1.0, 3.0]]))
    >>> gx.tolist(), gy.tolist()
    ([[1.0, 2.0, 0.0]], [[0.0, 0.0, 0.0]])
    """
    _check_tensors(h)
    if h.dim() < 2:
        raise ValueError(f"gradient needs a tensor of shape (..., H, W), got shape {tuple(h.shape)}")
    gx = torch.nn.functional.pad(h[..., :, 1:] - h[..., :, :-1], (0, 1))
    gy = torch.nn.functional.pad(h[..., 1:, :] - h[..., :-1, :], (0, 0, 0, 1))
    return gx, gy


def divergence(gx: torch.Tensor, gy: torch.Tensor) -> torch.Tensor:
    """Negative adjoint of :func:`gradient`; ``(..., H, W)`` in and out.

    >>> divergence(torch.tensor([[1.0, 1.0, 0.0]]), torch.zeros(1, 3)).tolist()
    [[1.0, 0.0, -1.0]]
    """
    _check_tensors(gx, gy)
    if gx.shape != gy.shape or gx.dim() < 2:
        raise ValueError(
            f"divergence needs two tensors of one shape (..., H, W), got {tuple(gx.shape)} and {tuple(gy.shape)}"
        )
    fx = gx[..., :, :-1]
    fy = gy[..., :-1, :]
    div_x = torch.nn.functional.pad(fx, (0, 1)) - torch.nn.functional.pad(fx, (1, 0))
    div_y = torch.nn.functional.pad(fy, (0, 0, 0, 1)) - torch.nn.functional.pad(fy, (0, 0, 1, 0))
    return div_x + div_y


def edge_domain(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Bool ``(..., H, W)`` x and y edges with an end on the mask (values above 0.5); see
    :func:`relief.core.gradients.edge_domain`. The last column of ``ex``, last row of ``ey`` are False.

    >>> ex, ey = edge_domain(torch.tensor([[0.0, 1.0, 0.0]]))
    >>> ex.tolist(), ey.tolist()
    ([[True, True, False]], [[False, False, False]])
    """
    _check_tensors(mask)
    if mask.dim() < 2:
        raise ValueError(f"edge_domain needs a tensor of shape (..., H, W), got shape {tuple(mask.shape)}")
    m = mask > 0.5
    ex = torch.zeros_like(m)
    ey = torch.zeros_like(m)
    ex[..., :, :-1] = m[..., :, :-1] | m[..., :, 1:]
    ey[..., :-1, :] = m[..., :-1, :] | m[..., 1:, :]
    return ex, ey


def integrate_poisson(gx: torch.Tensor, gy: torch.Tensor) -> torch.Tensor:
    """Least-squares (Neumann) integration of ``(..., H, W)`` gradients -> ``(..., H, W)`` height.

    torch has no DCT, so the divergence is mirrored into a ``(2H, 2W)`` even extension,
    whose periodic Poisson problem has the same eigenvalues as the DCT-II one; the solution
    restricted to the first quadrant is the Neumann solution. Zero mean, like the numpy
    :func:`relief.core.poisson.integrate_poisson`. Height units: gradient units times pixels.

    >>> ramp = torch.arange(4.0).repeat(3, 1)
    >>> integrate_poisson(*gradient(ramp))[0].round(decimals=4).tolist()  # the ramp, at zero mean
    [-1.5, -0.5, 0.5, 1.5]
    """
    f = divergence(gx, gy)
    height, width = f.shape[-2:]
    ext = torch.cat([f, f.flip(-1)], dim=-1)
    ext = torch.cat([ext, ext.flip(-2)], dim=-2)
    spectrum = torch.fft.rfft2(ext)
    ky = torch.arange(2 * height, dtype=f.dtype, device=f.device)
    kx = torch.arange(width + 1, dtype=f.dtype, device=f.device)
    eig = (
        -4.0 * torch.sin(math.pi * ky / (2 * height))[:, None] ** 2
        - 4.0 * torch.sin(math.pi * kx / (2 * width))[None, :] ** 2
    )
    eig[0, 0] = 1.0
    spectrum = spectrum / eig
    spectrum = _zero_dc(spectrum)
    return torch.fft.irfft2(spectrum, s=(2 * height, 2 * width))[..., :height, :width]


def _zero_dc(spectrum: torch.Tensor) -> torch.Tensor:
    """Drop the constant term (zero-mean height) without an in-place write autograd dislikes."""
    keep = torch.ones(spectrum.shape[-2:], dtype=spectrum.real.dtype, device=spectrum.device)
    keep[0, 0] = 0.0
    return spectrum * keep


def _gain(gx: torch.Tensor, gy: torch.Tensor, magnitude_map, gain_at_zero: float) -> torch.Tensor:
    """``magnitude_map(|g|) / |g|`` with its limit at 0, differentiable everywhere.

    The double ``where`` keeps the gradient of ``sqrt`` finite at ``|g| = 0``.
    """
    _check_tensors(gx, gy)
    if gx.shape != gy.shape:
        raise ValueError(f"gradient components differ in shape: {tuple(gx.shape)} and {tuple(gy.shape)}")
    m2 = gx * gx + gy * gy
    tiny = m2 < 1e-24
    m = torch.sqrt(torch.where(tiny, torch.ones_like(m2), m2))
    return torch.where(tiny, torch.full_like(m2, gain_at_zero), magnitude_map(m) / m)


def _check_tensors(*values) -> None:
    """A TypeError for anything but tensors (a numpy array belongs to :mod:`relief.core`)."""
    for value in values:
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"expected a torch.Tensor, got {type(value).__name__}; use relief.core for numpy arrays")


def _check_alpha(value: float, name: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive number, got {value}")

"""Gradient-domain operators: the sigmoid variant S, Phi1, Phi2, gradient and divergence.

Boundary convention (shared by every operator here, in numpy and in
:mod:`relief.torch_ops`): forward differences with a zero-flux (Neumann) far edge.
For a field ``h`` of shape ``(..., H, W)``::

    gx[..., i, j] = h[..., i, j+1] - h[..., i, j]    for j < W-1,   gx[..., i, W-1] = 0
    gy[..., i, j] = h[..., i+1, j] - h[..., i, j]    for i < H-1,   gy[..., H-1, j] = 0

``x`` runs along columns (to the right), ``y`` along rows (downwards, image order).
The divergence is the negative adjoint of that gradient, ``<grad h, g> = -<h, div g>``
for every ``h`` and every ``g`` (the last column of ``gx`` and last row of ``gy`` are
ignored, as the gradient never fills them). Gradients are in height units per pixel.
"""

from __future__ import annotations

import numpy as np


def sigmoid_variant(x, alpha: float):
    """The paper's sigmoid variant ``S(x, a) = (1 - exp(-a x)) / (1 + exp(-a x))``.

    Computed as the identical ``tanh(a x / 2)``, which does not overflow for large
    ``|a x|``. Properties: odd in ``x``, ``|S| < 1``, strictly increasing for ``a > 0``,
    ``S'(0) = a / 2``.

    >>> float(sigmoid_variant(0.0, 3.0))
    0.0
    """
    _check_alpha(alpha, "alpha")
    return np.tanh(0.5 * alpha * np.asarray(x))


def phi1(gx: np.ndarray, gy: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Compress a gradient field: the new magnitude is ``S(|g|, alpha)``, the direction kept.

    The paper writes ``Phi1(x, a) = S(||x||, a) x``. Read literally, that keeps large slopes
    (silhouette steps) almost unchanged (gain -> 1) while shrinking small ones, the opposite
    of the paper's own description ("boost small gradients while attenuating large slopes")
    and of its goal of removing discontinuities without a threshold. We therefore read
    ``x`` there as the unit direction: ``Phi1(g) = S(|g|, a) g / |g|``, so the magnitude is
    bounded by 1 (slope of 45 degrees in pixel units), small slopes are scaled by ``a / 2``,
    and a silhouette step of any height becomes a step of less than one pixel unit.
    ``docs/relief-core.md`` discusses the choice.

    Args:
        gx, gy: gradient components, any equal shapes, height units per pixel.
        alpha: compression strength, > 0.
    Returns:
        ``(gx', gy')`` with the input shape and dtype. Odd (``Phi1(-g) = -Phi1(g)``),
        ``|Phi1(g)| < 1``, and ``|Phi1(g)|`` increases strictly with ``|g|``.
    """
    _check_alpha(alpha, "alpha")
    gain = _gain(gx, gy, lambda m: np.tanh(0.5 * alpha * m), 0.5 * alpha)
    return gain * gx, gain * gy


def phi2(gx: np.ndarray, gy: np.ndarray, alpha1: float, alpha2: float) -> tuple[np.ndarray, np.ndarray]:
    """Band-pass a gradient field: magnitude ``S(|g|, alpha2) - S(|g|, alpha1)``, direction kept.

    The difference of two compressions (the paper's DoG-like filter), read with the unit
    direction as in :func:`phi1`. With ``alpha2 > alpha1`` the magnitude is zero at
    ``|g| = 0``, peaks at a middle slope ``m*`` (where
    ``alpha2 / cosh^2(alpha2 m / 2) = alpha1 / cosh^2(alpha1 m / 2)``) and decays to zero
    for large slopes, so both ends are suppressed.

    Args:
        gx, gy: gradient components, equal shapes, height units per pixel.
        alpha1, alpha2: the two strengths, ``0 < alpha1 < alpha2``.
    Returns:
        ``(gx', gy')`` with the input shape; odd and bounded by ``1``.
    """
    _check_alpha(alpha1, "alpha1")
    _check_alpha(alpha2, "alpha2")
    if not alpha1 < alpha2:
        raise ValueError(f"phi2 needs alpha1 < alpha2, got alpha1={alpha1}, alpha2={alpha2}")
    band = lambda m: np.tanh(0.5 * alpha2 * m) - np.tanh(0.5 * alpha1 * m)  # noqa: E731
    gain = _gain(gx, gy, band, 0.5 * (alpha2 - alpha1))
    return gain * gx, gain * gy


def gradient(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward-difference gradient of ``h`` with shape ``(..., H, W)``; see the module doc.

    >>> gx, gy = gradient(np.array([[0.0, 1.0, 3.0]]))
    >>> gx.tolist(), gy.tolist()
    ([[1.0, 2.0, 0.0]], [[0.0, 0.0, 0.0]])
    """
    h = np.asarray(h)
    if h.ndim < 2:
        raise ValueError(f"gradient needs an array of shape (..., H, W), got shape {h.shape}")
    gx = np.zeros_like(h)
    gy = np.zeros_like(h)
    gx[..., :, :-1] = h[..., :, 1:] - h[..., :, :-1]
    gy[..., :-1, :] = h[..., 1:, :] - h[..., :-1, :]
    return gx, gy


def divergence(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """Divergence, the negative adjoint of :func:`gradient`; ``(..., H, W)`` in and out.

    ``div(grad h)`` is the 5-point Laplacian with Neumann (mirror) boundaries.
    """
    gx = np.asarray(gx)
    gy = np.asarray(gy)
    if gx.shape != gy.shape or gx.ndim < 2:
        raise ValueError(f"divergence needs two arrays of one shape (..., H, W), got {gx.shape} and {gy.shape}")
    d = np.zeros(gx.shape, dtype=np.result_type(gx, gy))
    d[..., :, :-1] += gx[..., :, :-1]
    d[..., :, 1:] -= gx[..., :, :-1]
    d[..., :-1, :] += gy[..., :-1, :]
    d[..., 1:, :] -= gy[..., :-1, :]
    return d


def edge_domain(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The forward-difference edges with at least one end on the mask.

    Args:
        mask: ``(..., H, W)`` bool, or numbers where values above 0.5 are inside.
    Returns:
        ``(ex, ey)`` bool of the same shape: ``ex[..., i, j]`` for the edge from ``(i, j)`` to
        ``(i, j + 1)``, ``ey`` for ``(i, j)`` to ``(i + 1, j)``; False on the last column of
        ``ex`` and the last row of ``ey``, where :func:`gradient` has no edge.
    """
    m = np.asarray(mask) > 0.5
    ex = np.zeros(m.shape, dtype=bool)
    ey = np.zeros(m.shape, dtype=bool)
    ex[..., :, :-1] = m[..., :, :-1] | m[..., :, 1:]
    ey[..., :-1, :] = m[..., :-1, :] | m[..., 1:, :]
    return ex, ey


def _gain(gx, gy, magnitude_map, gain_at_zero: float) -> np.ndarray:
    """``magnitude_map(|g|) / |g|``, with its limit at ``|g| = 0``."""
    gx = np.asarray(gx)
    gy = np.asarray(gy)
    if gx.shape != gy.shape:
        raise ValueError(f"gradient components differ in shape: {gx.shape} and {gy.shape}")
    m = np.hypot(gx, gy)
    tiny = m < 1e-12
    safe = np.where(tiny, 1.0, m)
    return np.where(tiny, gain_at_zero, magnitude_map(safe) / safe).astype(np.result_type(gx, gy), copy=False)


def _check_alpha(value: float, name: str) -> None:
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {value}")

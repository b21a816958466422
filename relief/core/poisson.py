"""Poisson integration: the height whose gradient best matches a given gradient field.

Both solvers minimise ``sum (grad h - g)^2`` over the edges of the pixel grid, with the
gradient of :mod:`relief.core.gradients`. Units: if ``g`` is in height units per pixel,
the returned height is in those height units (gradient units times pixels).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import scipy.fft
import scipy.ndimage
import scipy.sparse.linalg

from relief.core.gradients import divergence, edge_domain, gradient


def integrate_poisson(gx: np.ndarray, gy: np.ndarray, *, workers: int | None = None) -> np.ndarray:
    """Least-squares integration over the whole grid (Neumann boundary), by a DCT solve.

    The normal equations ``div grad h = div g`` use the Neumann Laplacian, which the
    type-II DCT diagonalises exactly (eigenvalues ``-4 sin^2(pi k / 2N)`` per axis), so the
    result is the exact least-squares solution, not an approximation. The free constant is
    fixed by giving ``h`` zero mean.

    Args:
        gx, gy: ``(H, W)`` gradient components (float32 or float64), height units per pixel.
        workers: threads for the FFT; defaults to all cores.
    Returns:
        ``(H, W)`` height with zero mean, dtype of the input (float32 stays float32).

    >>> from relief.core.gradients import gradient
    >>> ramp = np.tile(np.arange(4.0), (3, 1))
    >>> integrate_poisson(*gradient(ramp))[0].round(6).tolist()  # the ramp, at zero mean
    [-1.5, -0.5, 0.5, 1.5]
    """
    f = divergence(gx, gy)
    if f.ndim != 2:
        raise ValueError(f"integrate_poisson needs (H, W) arrays, got shape {f.shape}")
    if not np.issubdtype(f.dtype, np.floating):
        f = f.astype(np.float64)
    return solve_neumann_poisson(f, workers=workers, overwrite=True)


# A float32 solve is asked for no smaller relative residual: CG in float32 can stall short
# of a residual near its rounding (1.2e-7 per step). 1e-5 keeps a margin of about 100x; 1e-6
# still converged on the example portrait's frame weight (46 iterations), smaller was not tried.
FLOAT32_MIN_RTOL = 1e-5

# The preconditioner's grid reaches this many pixels, or this share of the part's long side,
# beyond the part's box on every side (docs/benchmarks.md, the masked Poisson solve).
PRECONDITIONER_MARGIN = 8
PRECONDITIONER_MARGIN_SHARE = 0.1


def integrate_poisson_masked(
    gx: np.ndarray,
    gy: np.ndarray,
    mask: np.ndarray,
    *,
    rtol: float = 1e-6,
    max_iter: int = 500,
    dtype=np.float64,
) -> np.ndarray:
    """Least-squares integration with the height held at zero outside ``mask``.

    Unknowns are the pixels inside the mask; every grid edge touching the mask takes part
    (an edge from a background pixel into the mask keeps its target, so the silhouette step
    is whatever ``g`` says there, for example a compressed one); edges with both ends
    outside are dropped. Solved with conjugate gradients preconditioned by the DCT solve of
    :func:`integrate_poisson`, which converges in a few dozen iterations on person masks.

    The mask's 4-connected parts share no edge (a held pixel lies between them), so each is
    solved on its own bounding box and a pixel around it: a small person in a large photo, or
    a street's pedestrians, cost their boxes, not the whole grid each iteration.

    Args:
        gx, gy: ``(H, W)`` gradient components, height units per pixel.
        mask: ``(H, W)`` boolean, True where the height is free.
        rtol: relative residual at which CG stops (for each part).
        max_iter: CG iteration cap; a warning is raised if it is reached.
        dtype: the solve's float type. ``np.float32`` takes 0.6-0.7x the time of float64 (half
            the memory traffic in every iteration's DCTs and array steps; docs/benchmarks.md,
            the masked Poisson solve in float32) and is within a few parts per million of it;
            it needs ``rtol >= FLOAT32_MIN_RTOL``, above float32's rounding.
    Returns:
        ``(H, W)`` float64 height, exactly 0 outside the mask.
    """
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise ValueError(f"integrate_poisson_masked solves in float32 or float64, not {dtype}")
    if dtype == np.float32 and rtol < FLOAT32_MIN_RTOL:
        raise ValueError(f"a float32 solve cannot reach rtol={rtol}; use rtol >= {FLOAT32_MIN_RTOL} or float64")
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != np.shape(gx) or mask.ndim != 2:
        raise ValueError(f"mask shape {mask.shape} does not match gradient shape {np.shape(gx)}")
    if not mask.any():
        return np.zeros(mask.shape)
    if mask.all():
        # No pixel is held: the pure Neumann problem, whose constant we fix at min = 0.
        h = integrate_poisson(np.asarray(gx, np.float64), np.asarray(gy, np.float64))
        return h - h.min()
    rows, cols = mask.shape
    labels, count = scipy.ndimage.label(mask)  # 4-connected: the parts the edges join
    height = np.zeros(mask.shape)
    for label, (row_span, col_span) in enumerate(scipy.ndimage.find_objects(labels), start=1):
        box = (slice(max(row_span.start - 1, 0), min(row_span.stop + 1, rows)),
               slice(max(col_span.start - 1, 0), min(col_span.stop + 1, cols)))
        part = labels[box] == label
        if count == 1 and part.shape == mask.shape:
            part = mask
        open_sides = (box[0].start > 0, box[0].stop < rows, box[1].start > 0, box[1].stop < cols)
        solved = _integrate_part(np.asarray(gx)[box], np.asarray(gy)[box], part, rtol=rtol, max_iter=max_iter,
                                 open_sides=open_sides, dtype=dtype)
        height[box][part] = solved[part]
    return height


def _integrate_part(gx: np.ndarray, gy: np.ndarray, mask: np.ndarray, *, rtol: float, max_iter: int,
                    open_sides: tuple[bool, bool, bool, bool] = (False,) * 4, dtype=np.float64) -> np.ndarray:
    """:func:`integrate_poisson_masked` on one grid, by preconditioned CG in ``dtype``; ``mask``
    holds at least one pixel and frees at least one. ``open_sides``: whether the grid's top,
    bottom, left and right edges are inside a larger photo (else on its border)."""
    edge_x, edge_y = edge_domain(mask)
    gx = np.where(edge_x, gx, 0.0).astype(dtype, copy=False)
    gy = np.where(edge_y, gy, 0.0).astype(dtype, copy=False)
    weight_x, weight_y = edge_x.astype(dtype), edge_y.astype(dtype)  # products in dtype, not promoted
    n = int(mask.sum())

    def embed(values: np.ndarray) -> np.ndarray:
        full = np.zeros(mask.shape, dtype)
        full[mask] = values
        return full

    def normal_operator(values: np.ndarray) -> np.ndarray:
        hx, hy = gradient(embed(values))
        return -divergence(hx * weight_x, hy * weight_y)[mask]

    # The preconditioner's grid: the part's box, widened by a margin on the sides where the
    # box is inside the photo (the Neumann edge then lies away from the held pixels around
    # the part: fewer iterations on a small part; on the photo's own border the operator is
    # Neumann too) to sizes the FFT is fast at (a prime side is several times slower).
    rows, cols = mask.shape
    margin = max(PRECONDITIONER_MARGIN, int(PRECONDITIONER_MARGIN_SHARE * max(rows, cols)))
    (top, rows_wide), (left, cols_wide) = (_widened(rows, margin, *open_sides[:2]),
                                           _widened(cols, margin, *open_sides[2:]))
    grid = (rows_wide, cols_wide)
    window = (slice(top, top + rows), slice(left, left + cols))

    def preconditioner(values: np.ndarray) -> np.ndarray:
        # The pseudo-inverse of a larger grid's Neumann Laplacian, restricted to the mask: a
        # symmetric positive definite approximation of the inverse of the masked operator.
        wide = np.zeros(grid, dtype)
        wide[window][mask] = values
        return -solve_neumann_poisson(wide, overwrite=True)[window][mask]

    rhs = -divergence(gx, gy)[mask]
    operator = scipy.sparse.linalg.LinearOperator((n, n), matvec=normal_operator, dtype=dtype)
    precond = scipy.sparse.linalg.LinearOperator((n, n), matvec=preconditioner, dtype=dtype)
    solution, info = scipy.sparse.linalg.cg(operator, rhs, M=precond, rtol=rtol, maxiter=max_iter)
    if info > 0:
        warnings.warn(f"masked Poisson solve stopped after {max_iter} iterations before rtol={rtol}", stacklevel=3)
    return embed(solution)


def _widened(length: int, margin: int, before: bool, after: bool) -> tuple[int, int]:
    """Where a side of ``length`` pixels starts in the preconditioner's grid and that grid's
    length: ``margin`` more on each open end, then the next fast FFT length (the rest on an
    open end; none if both ends are closed)."""
    if not (before or after):
        return 0, length
    wide = scipy.fft.next_fast_len(length + margin * (before + after), real=True)
    extra = wide - length
    return (extra // 2 if before and after else extra if before else 0), wide


def solve_neumann_poisson(f: np.ndarray, *, workers: int | None = None, overwrite: bool = False) -> np.ndarray:
    """Solve ``div grad h = f`` with Neumann boundaries; ``(H, W)`` in and out, zero-mean ``h``.

    ``f`` should sum to zero (it does whenever it is a divergence); its mean is dropped,
    which gives the least-squares solution otherwise. ``overwrite`` lets the FFT reuse ``f``.
    """
    f = np.asarray(f)
    workers = workers or -1
    spectrum = scipy.fft.dctn(f, type=2, norm="ortho", workers=workers, overwrite_x=overwrite)
    spectrum /= _laplacian_eigenvalues(*f.shape, spectrum.dtype)
    spectrum[0, 0] = 0.0
    return scipy.fft.idctn(spectrum, type=2, norm="ortho", workers=workers, overwrite_x=True)


# Eigenvalue grids up to this many pixels are kept for the next solve of their size (a CG's
# preconditioner solves dozens); larger ones are recomputed rather than held in memory.
CACHED_EIGENVALUE_PIXELS = 1 << 21


def _laplacian_eigenvalues(height: int, width: int, dtype) -> np.ndarray:
    """``(H, W)`` eigenvalues of the Neumann 5-point Laplacian in the DCT-II basis (DC set to
    1), read-only."""
    if height * width <= CACHED_EIGENVALUE_PIXELS:
        return _kept_eigenvalues(height, width, np.dtype(dtype))
    return _eigenvalues(height, width, dtype)


@functools.lru_cache(maxsize=8)
def _kept_eigenvalues(height: int, width: int, dtype) -> np.ndarray:
    return _eigenvalues(height, width, dtype)


def _eigenvalues(height: int, width: int, dtype) -> np.ndarray:
    ky = -4.0 * np.sin(np.pi * np.arange(height) / (2 * height)) ** 2
    kx = -4.0 * np.sin(np.pi * np.arange(width) / (2 * width)) ** 2
    eig = (ky[:, None] + kx[None, :]).astype(dtype)
    eig[0, 0] = 1.0
    eig.flags.writeable = False
    return eig

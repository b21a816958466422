"""Benchmark: the DCT Poisson solve against an algebraic multigrid solve of the same system.

Both solve ``div grad h = div g`` (Neumann Laplacian, 5-point) for a 1024x1024 gradient
field of a random smooth-plus-noise height. The reference is pyamg's Ruge-Stuben solver on
the sparse matrix (the usual library choice for large Poisson systems); its setup and
solve are timed separately. The script checks that the solutions agree and prints the
times and their ratio. Goal: at most 60 ms per float32 DCT solve on the 2-core machine.

    python benchmarks/poisson.py [--size 1024] [--repeats 10]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import pyamg
import scipy.sparse

from relief.core import divergence, gradient, integrate_poisson


def neumann_laplacian(rows: int, cols: int) -> scipy.sparse.csr_matrix:
    """The sparse matrix of ``div grad`` with relief.core's boundary convention."""
    def second_difference(n):
        main = np.full(n, -2.0)
        main[0] = main[-1] = -1.0
        return scipy.sparse.diags([np.ones(n - 1), main, np.ones(n - 1)], [-1, 0, 1])
    return (scipy.sparse.kron(scipy.sparse.eye(rows), second_difference(cols))
            + scipy.sparse.kron(second_difference(rows), scipy.sparse.eye(cols))).tocsr()


def test_field(size: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size] / size
    return 200 * np.sin(7 * xx) * np.cos(5 * yy) + rng.normal(size=(size, size))


def best_of(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - started)
    return float(np.median(times)), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    n = args.size
    h = test_field(n)
    gx64, gy64 = gradient(h)
    gx32, gy32 = gx64.astype(np.float32), gy64.astype(np.float32)

    integrate_poisson(gx32, gy32)  # warm the FFT plan cache
    t32, out32 = best_of(lambda: integrate_poisson(gx32, gy32), args.repeats)
    t64, out64 = best_of(lambda: integrate_poisson(gx64, gy64), args.repeats)

    started = time.perf_counter()
    solver = pyamg.ruge_stuben_solver(neumann_laplacian(n, n))
    t_setup = time.perf_counter() - started
    rhs = divergence(gx64, gy64).ravel()
    started = time.perf_counter()
    ref = solver.solve(rhs, tol=1e-10, maxiter=200).reshape(n, n)
    t_solve = time.perf_counter() - started
    ref -= ref.mean()

    scale = np.abs(h - h.mean()).max()
    err64 = np.abs(out64 - ref).max() / scale
    err32 = np.abs(out32 - ref).max() / scale
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    print(f"size {n}x{n}, median of {args.repeats}")
    print(f"DCT solve float32: {t32 * 1e3:8.1f} ms   (goal <= 60 ms)")
    print(f"DCT solve float64: {t64 * 1e3:8.1f} ms")
    print(f"pyamg Ruge-Stuben: {t_solve * 1e3:8.1f} ms solve + {t_setup * 1e3:.1f} ms setup")
    print(f"ratio pyamg solve / DCT float32: {t_solve / t32:.1f}x  (with setup {(t_solve + t_setup) / t32:.1f}x)")
    print(f"max difference to pyamg relative to the height range: float64 {err64:.1e}, float32 {err32:.1e}")
    if not (err64 < 1e-6 and err32 < 1e-4):
        raise SystemExit("solutions disagree")


if __name__ == "__main__":
    main()

"""Benchmark of the frame weight (relief.core.compose.frame_weight): how much of a person cut
by the frame keeps its height, the harmonic function from 0 on the cut edge to 1 on the
outline, solved at 256 px on the long side.

It was a direct sparse solve (SuperLU, minimum-degree ordering of A + A^T); it is now the
masked Poisson solve (preconditioned CG) of the step's negated gradient: in float64 at rtol
1e-6 until stop 45, now in float32 at ``FRAME_WEIGHT_RTOL``. The reference is the direct
solve, as before, in the same process, and the float64 CG beside it. Masks: the
example portrait's automatic mask at 873x1024 (a bust cut by the bottom edge), the same
inside an oval plaque's picture area (the plaque's outline cuts it too), and three persons
standing on the bottom edge of a 1024 px photo (scikit-image's astronaut is cut likewise).
Median of 7 alternating runs after a warm-up, the ratio, and the largest difference of the
two weights (in [0, 1]).

    python benchmarks/frame_weight.py
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import scipy.sparse
import scipy.sparse.linalg
from alternating import alternating

from relief.core.compose import FRAME_WEIGHT_RTOL, frame_cut, frame_weight
from relief.persons import PersonSegmenter
from relief.photos import read_photo
from relief.plaque import PlaqueShape, picture_inside

ROOT = Path(__file__).resolve().parents[1]


def direct(mask: np.ndarray, side: int = 256, inside: np.ndarray | None = None) -> np.ndarray:
    """``frame_weight`` as it was: the 5-point Laplacian's system solved by SuperLU."""
    rows, cols = mask.shape
    scale = min(1.0, side / max(rows, cols))
    small = (max(2, round(cols * scale)), max(2, round(rows * scale)))
    inside_small = None
    if inside is not None:
        inside_small = cv2.resize(np.asarray(inside, np.float32), small, interpolation=cv2.INTER_AREA) > 0.5
        mask = mask & inside
    m = cv2.resize(mask.astype(np.float32), small, interpolation=cv2.INTER_AREA) > 0.5
    free = m & ~frame_cut(m, inside_small)
    weight = np.where(m, 0.0, 1.0)
    index = -np.ones(m.shape, np.int64)
    index[free] = np.arange(int(free.sum()))
    r, c = np.nonzero(free)
    me = index[r, c]
    rows_i, cols_i, values, rhs = [me], [me], [np.zeros(len(me))], np.zeros(len(me))
    for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        rr, cc = r + dr, c + dc
        on_grid = (rr >= 0) & (rr < m.shape[0]) & (cc >= 0) & (cc < m.shape[1])
        values[0] = values[0] + on_grid
        neighbour = np.full(len(me), -1)
        neighbour[on_grid] = index[rr[on_grid], cc[on_grid]]
        unknown = neighbour >= 0
        rows_i.append(me[unknown])
        cols_i.append(neighbour[unknown])
        values.append(-np.ones(int(unknown.sum())))
        known = on_grid & ~unknown
        rhs[known] += weight[rr[known], cc[known]]
    matrix = scipy.sparse.csr_matrix((np.concatenate(values), (np.concatenate(rows_i), np.concatenate(cols_i))),
                                     shape=(len(me), len(me)))
    weight[free] = scipy.sparse.linalg.spsolve(matrix, rhs, permc_spec="MMD_AT_PLUS_A")
    full = cv2.resize(weight, (cols, rows), interpolation=cv2.INTER_LINEAR)
    return np.where(mask, np.clip(full, 0.0, 1.0), 0.0)


def three_standing(side: int = 1024) -> np.ndarray:
    """Three person-like shapes (a head and a body each) standing on the bottom edge."""
    mask = np.zeros((side, side), np.uint8)
    for centre, top in ((200, 300), (520, 200), (820, 380)):
        cv2.circle(mask, (centre, top + 60), 60, 1, -1)
        cv2.ellipse(mask, (centre, side), (130, side - top - 110), 0, 180, 360, 1, -1)
    return mask > 0


def main() -> None:
    way_label = {"float64": "float64, rtol 1e-6, before stop 45", "float32": f"float32, rtol {FRAME_WEIGHT_RTOL:g}"}
    rgb = read_photo(ROOT / "examples" / "photos" / "grace_hopper.jpg").rgb
    portrait = cv2.resize(rgb, (873, 1024), interpolation=cv2.INTER_AREA)
    bust = PersonSegmenter().instances(portrait) > 0
    oval = picture_inside(PlaqueShape(shape="oval"), 150.0, 176.0, bust.shape)
    cases = {"portrait (bust)": (bust, None), "portrait in an oval plaque": (bust, oval),
             "three standing on the edge": (three_standing(), None)}
    for name, (mask, inside) in cases.items():
        medians, results = alternating({
            "direct": lambda: direct(mask, inside=inside),
            "float64": lambda: frame_weight(mask, inside=inside, rtol=1e-6, dtype=np.float64),
            "float32": lambda: frame_weight(mask, inside=inside)}, repeats=7)
        for way in ("float64", "float32"):
            difference = float(np.abs(results["direct"] - results[way]).max())
            print(f"{name} ({mask.shape[1]}x{mask.shape[0]}): direct {1000 * medians['direct']:.1f} ms, masked CG "
                  f"({way_label[way]}) {1000 * medians[way]:.1f} ms, ratio {medians[way] / medians['direct']:.3f}; "
                  f"largest difference {difference:.1e}")
        print(f"  float32 against float64: ratio {medians['float32'] / medians['float64']:.3f}")


if __name__ == "__main__":
    main()

"""Benchmark of the face canvas's z-buffer (relief.core.raster.rasterise_depth).

The face mesh's 898 triangles were rasterised one at a time, each over its box of one
shared pixel grid; now every triangle's box pixels are worked out at once (in chunks of
``CHUNK_PIXELS``) and the nearest kept with ``np.maximum.at``. The reference is the loop, as
before, in the same process. The example portrait's face (the face detector's box, the
mesh's landmarks) rasterised at 64, 128 (``relief.canvas.RASTER_SIDE``, what relief-predict
and relief-canvas use) and 256 px across: median of 7 alternating runs after a warm-up, the
ratio, and whether depth and coverage are identical.

    python benchmarks/raster.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from alternating import alternating

from relief.canvas import FaceMesher, face_triangles, relative_to_outline
from relief.core.raster import rasterise_depth
from relief.persons import PersonSegmenter
from relief.photos import read_photo

ROOT = Path(__file__).resolve().parents[1]


def per_triangle(vertices: np.ndarray, triangles: np.ndarray, shape: tuple[int, int]):
    """``rasterise_depth`` as it was: a loop over the triangles."""
    rows, cols = shape
    depth = np.full(shape, -np.inf)
    corners = vertices[triangles]
    low = np.clip(np.floor(corners[:, :, :2].min(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    high = np.clip(np.ceil(corners[:, :, :2].max(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    grid_y, grid_x = np.mgrid[:rows, :cols].astype(np.float64)
    for (x0, y0), (x1, y1), tri in zip(low.tolist(), high.tolist(), corners.tolist()):
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        y, x = grid_y[y0:y1 + 1, x0:x1 + 1], grid_x[y0:y1 + 1, x0:x1 + 1]
        wa = ((bx - x) * (cy - y) - (by - y) * (cx - x)) / area
        wb = ((cx - x) * (ay - y) - (cy - y) * (ax - x)) / area
        wc = 1.0 - wa - wb
        inside = (wa >= -1e-9) & (wb >= -1e-9) & (wc >= -1e-9)
        if not inside.any():
            continue
        patch = depth[y0:y1 + 1, x0:x1 + 1]
        np.maximum(patch, np.where(inside, wa * az + wb * bz + wc * cz, -np.inf), out=patch)
    covered = np.isfinite(depth)
    return np.where(covered, depth, 0.0).astype(np.float32), covered


def main() -> None:
    rgb = read_photo(ROOT / "examples" / "photos" / "grace_hopper.jpg").rgb
    mesher = FaceMesher()
    points = relative_to_outline(mesher.landmarks(rgb, PersonSegmenter().faces(rgb)[0]), mesher.outline)
    triangles = face_triangles()
    (x0, y0), (x1, y1) = np.floor(points[:, :2].min(axis=0)), np.ceil(points[:, :2].max(axis=0))
    for side in (64, 128, 256):
        step = max(x1 - x0 + 1, y1 - y0 + 1) / side
        local = np.column_stack([(points[:, 0] - x0) / step, (points[:, 1] - y0) / step, points[:, 2]])
        shape = (int(np.ceil((y1 - y0 + 1) / step)) + 1, int(np.ceil((x1 - x0 + 1) / step)) + 1)
        medians, results = alternating({"per triangle": lambda: per_triangle(local, triangles, shape),
                                        "all at once": lambda: rasterise_depth(local, triangles, shape)}, repeats=7)
        (old_depth, old_covered), (new_depth, new_covered) = results["per triangle"], results["all at once"]
        same = np.array_equal(old_depth, new_depth) and np.array_equal(old_covered, new_covered)
        print(f"{side} px across ({shape[1]}x{shape[0]}, {int(new_covered.sum())} pixels covered): per triangle "
              f"{1000 * medians['per triangle']:.1f} ms, all at once {1000 * medians['all at once']:.1f} ms, ratio "
              f"{medians['all at once'] / medians['per triangle']:.3f}; identical: {same}")


if __name__ == "__main__":
    main()

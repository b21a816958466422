"""Triangles rasterised to a depth image: a z-buffer on numpy arrays.

Used for the face canvas (:mod:`relief.canvas`): the face mesh's landmarks, in photo
pixels with their depth, over the canonical mesh's triangles.
"""

from __future__ import annotations

import numpy as np

# The candidate pixels (every pixel of every triangle's box) are worked out this many at a
# time at most: a face patch has about 30 000, a huge triangle on a large image would not fit.
CHUNK_PIXELS = 1 << 22


def rasterise_depth(vertices: np.ndarray, triangles: np.ndarray, shape: tuple[int, int]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """The nearest surface of ``triangles`` at every pixel centre.

    Args:
        vertices: ``(N, 3)``: column and row (pixels, centres at integers) and nearness
            (any unit, larger is nearer the viewer).
        triangles: ``(T, 3)`` vertex indices.
        shape: ``(H, W)`` of the image.
    Returns:
        ``(depth, covered)``: ``(H, W)`` float32 nearness, linear over each triangle, the
        largest where triangles overlap (0 where none covers), and ``(H, W)`` bool.

    >>> depth, covered = rasterise_depth(np.array([[0, 0, 1.0], [4, 0, 1.0], [0, 4, 3.0]]),
    ...                                  np.array([[0, 1, 2]]), (5, 5))
    >>> int(covered.sum()), float(depth[2, 0]), float(depth[0, 4])
    (15, 2.0, 1.0)
    """
    vertices = np.asarray(vertices, np.float64)
    triangles = np.asarray(triangles, np.int64).reshape(-1, 3)
    rows, cols = shape
    depth = np.full(rows * cols, -np.inf)
    corners = vertices[triangles]  # (T, 3, 3)
    low = np.clip(np.floor(corners[:, :, :2].min(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    high = np.clip(np.ceil(corners[:, :, :2].max(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    # The corners' nine coordinates, each contiguous (indexed per candidate pixel below).
    ax, ay, az, bx, by, bz, cx, cy, cz = (np.ascontiguousarray(v) for v in corners.reshape(-1, 9).T)
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    widths, heights = (high - low + 1).T
    # Every pixel of each (not degenerate) triangle's box is a candidate, all triangles at once
    # (a loop over a face's 898 triangles took 17x as long).
    counts = np.where(np.abs(area) >= 1e-12, widths * heights, 0)
    ends = np.cumsum(counts)
    start = 0
    while start < len(triangles):
        stop = max(int(np.searchsorted(ends, (ends[start - 1] if start else 0) + CHUNK_PIXELS, side="right")),
                   start + 1)
        _rasterise_some(depth, np.arange(start, stop), counts, low, widths,
                        (ax, ay, az, bx, by, bz, cx, cy, cz, area), cols)
        start = stop
    depth = depth.reshape(rows, cols)
    covered = np.isfinite(depth)
    return np.where(covered, depth, 0.0).astype(np.float32), covered


def _rasterise_some(depth: np.ndarray, chosen: np.ndarray, counts: np.ndarray, low: np.ndarray, widths: np.ndarray,
                    corners: tuple, cols: int) -> None:
    """The ``chosen`` triangles' nearest surface into the flat z-buffer ``depth``;
    ``corners``: per triangle, its corners' columns, rows and nearness and its doubled area."""
    owner = np.repeat(chosen, counts[chosen])
    if not len(owner):
        return
    first = np.cumsum(counts[chosen]) - counts[chosen]
    k = np.arange(len(owner)) - np.repeat(first, counts[chosen])  # the pixel's place in its box, row-major
    x = (low[owner, 0] + k % widths[owner]).astype(np.float64)
    y = (low[owner, 1] + k // widths[owner]).astype(np.float64)
    ax, ay, az, bx, by, bz, cx, cy, cz, area = (v[owner] for v in corners)
    # Barycentric weights; a small tolerance so that pixels on a shared edge are covered.
    wa = ((bx - x) * (cy - y) - (by - y) * (cx - x)) / area
    wb = ((cx - x) * (ay - y) - (cy - y) * (ax - x)) / area
    wc = 1.0 - wa - wb
    inside = (wa >= -1e-9) & (wb >= -1e-9) & (wc >= -1e-9)
    at = y[inside].astype(np.int64) * cols + x[inside].astype(np.int64)
    np.maximum.at(depth, at, (wa * az + wb * bz + wc * cz)[inside])

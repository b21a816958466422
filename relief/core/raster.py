"""Triangles rasterised to a depth image: a z-buffer on numpy arrays.

Used for the face canvas (:mod:`relief.canvas`): the face mesh's landmarks, in photo
pixels with their depth, over the canonical mesh's triangles.
"""

from __future__ import annotations

import numpy as np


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
    triangles = np.asarray(triangles, np.int64)
    rows, cols = shape
    depth = np.full(shape, -np.inf)
    corners = vertices[triangles]  # (T, 3, 3)
    low = np.clip(np.floor(corners[:, :, :2].min(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    high = np.clip(np.ceil(corners[:, :, :2].max(axis=1)).astype(np.int64), 0, [cols - 1, rows - 1])
    # One pixel grid, sliced per triangle (a grid per triangle costs more than the triangle).
    grid_y, grid_x = np.mgrid[:rows, :cols].astype(np.float64)
    for (x0, y0), (x1, y1), tri in zip(low.tolist(), high.tolist(), corners.tolist()):
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = tri
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        y, x = grid_y[y0:y1 + 1, x0:x1 + 1], grid_x[y0:y1 + 1, x0:x1 + 1]
        # Barycentric weights; a small tolerance so that pixels on a shared edge are covered.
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

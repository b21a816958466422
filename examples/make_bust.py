"""Make ``examples/bust.exr``: an analytic portrait bust in front of a wall, as a depth map.

The bust is a smooth union of height fields (shoulders, neck, head, nose, brow, ears, eye
sockets, lips) seen by an orthographic camera 1 m from the wall, so the depth is metric
and the file states its pixel size. Run ``python examples/make_bust.py`` to rebuild it;
the result is deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relief.exr import write_exr

WIDTH, HEIGHT = 256, 320
PIXEL_SIZE_M = 0.002
WALL_DEPTH_M = 1.0


def _dome(x, y, cx, cy, rx, ry, depth, base=0.0):
    """Half-ellipsoid height: ``base + depth * sqrt(1 - r^2)`` inside, -inf outside."""
    r2 = ((x - cx) / rx) ** 2 + ((y - cy) / ry) ** 2
    return np.where(r2 < 1, base + depth * np.sqrt(np.clip(1 - r2, 0, 1)), -np.inf)


def _bump(x, y, cx, cy, sx, sy, amplitude):
    return amplitude * np.exp(-0.5 * (((x - cx) / sx) ** 2 + ((y - cy) / sy) ** 2))


def _smooth_max(a, b, k=0.01):
    """Union of two height fields with a rounded seam of about ``k`` metres."""
    a = np.where(np.isfinite(a), a, -1.0)
    b = np.where(np.isfinite(b), b, -1.0)
    return np.maximum(a, b) + k * np.log1p(np.exp(-np.abs(a - b) / k))


def bust_height() -> np.ndarray:
    """``(HEIGHT, WIDTH)`` height above the wall in metres (0 on the wall)."""
    cols = np.arange(WIDTH) - (WIDTH - 1) / 2
    rows = (HEIGHT - 1) / 2 - np.arange(HEIGHT)
    x, y = np.meshgrid(cols * PIXEL_SIZE_M, rows * PIXEL_SIZE_M)
    top = -0.32
    shoulders = _dome(x, y, 0.0, top, 0.24, 0.17, 0.09, base=0.02)
    # The neck sinks into the shoulders instead of ending in a step.
    sink = np.clip((y + 0.24) / 0.12, 0.0, 1.0)
    column = _dome(x, 0 * y, 0.0, 0.0, 0.05, 1.0, 0.05, base=0.07)
    neck = np.where((y < 0.04) & np.isfinite(column), sink * np.where(np.isfinite(column), column, 0.0), -np.inf)
    head = _dome(x, y, 0.0, 0.115, 0.085, 0.112, 0.075, base=0.085)
    ears = np.maximum(_dome(x, y, -0.086, 0.105, 0.016, 0.03, 0.02, base=0.1),
                      _dome(x, y, 0.086, 0.105, 0.016, 0.03, 0.02, base=0.1))
    h = _smooth_max(_smooth_max(shoulders, neck), _smooth_max(head, ears))
    face = np.isfinite(head)
    features = (
        _bump(x, y, 0.0, 0.105, 0.009, 0.022, 0.022)  # nose
        + _bump(x, y, 0.0, 0.148, 0.05, 0.008, 0.008)  # brow
        - _bump(x, y, -0.03, 0.135, 0.012, 0.008, 0.010)  # eye sockets
        - _bump(x, y, 0.03, 0.135, 0.012, 0.008, 0.010)
        + _bump(x, y, 0.0, 0.066, 0.018, 0.004, 0.004)  # lips
        - _bump(x, y, 0.0, 0.061, 0.02, 0.0015, 0.003)
    )
    h = h + np.where(face, features, 0.0)
    return np.clip(h, 0.0, None)


def main() -> None:
    depth = (WALL_DEPTH_M - bust_height()).astype(np.float32)
    out = Path(__file__).with_name("bust.exr")
    write_exr(out, {"Z": depth}, attributes={"pixel_size": PIXEL_SIZE_M, "units": "m"})
    print(f"wrote {out}: {WIDTH}x{HEIGHT}, depth {depth.min():.3f}..{depth.max():.3f} m")


if __name__ == "__main__":
    main()

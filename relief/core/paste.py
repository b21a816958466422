"""One person's relief replaced by a better one, in the gradient domain.

A person far smaller than the training persons is worth a second structure pass in a crop
of its own (:mod:`relief.person_crops`); the crop's relief then has to enter the whole
photo's without a seam and without losing how the person stands against its neighbours.
:func:`paste_person` does it as a correction that is zero off the person: on every grid edge
between the person's pixels, and between them and the background, the gradient becomes the
crop's; on the edges to another person it stays the whole relief's (the whole pass saw both
persons and set which stands above the other); the correction is their least-squares
integral with everything off the person held. Nothing outside the person moves.
"""

from __future__ import annotations

import numpy as np

from relief.core.gradients import edge_domain, gradient
from relief.core.poisson import integrate_poisson_masked


def paste_person(height: np.ndarray, piece: np.ndarray, labels: np.ndarray, label: int,
                 box: tuple[int, int, int, int], *, rtol: float = 1e-5) -> np.ndarray:
    """``height`` with person ``label``'s gradients taken from ``piece``.

    Args:
        height: ``(H, W)`` relief in pixel units, 0 on the background.
        piece: ``(y1 - y0, x1 - x0)`` heights of the same units over ``box`` (any offset:
            only their differences are used).
        labels: ``(H, W)`` instance ids, 0 on the background.
        label: the person to replace; its pixels must lie inside ``box``.
        box: ``(x0, y0, x1, y1)`` pixels, inside the photo.
        rtol: the correction's relative residual.
    Returns:
        ``(H, W)`` float64: ``height`` off the person, the corrected relief (clipped at 0) on it.

    A flat person given a ramp standing on the background takes it, its neighbour untouched:

    >>> labels = np.zeros((6, 9), np.uint8); labels[1:5, 1:4] = 1; labels[1:5, 5:8] = 2
    >>> height = np.where(labels > 0, 1.0, 0.0)
    >>> ramp = np.where(labels == 1, np.tile(np.arange(9.0), (6, 1)), 0.0)
    >>> out = paste_person(height, ramp, labels, 1, (0, 0, 9, 6))
    >>> np.round(out[2], 3).tolist(), bool((out[labels == 2] == 1.0).all())
    ([0.0, 1.0, 2.0, 3.0, 0.0, 1.0, 1.0, 1.0, 0.0], True)
    """
    height = np.asarray(height, dtype=np.float64)
    x0, y0, x1, y1 = box
    ids = np.asarray(labels)[y0:y1, x0:x1]
    piece = np.asarray(piece, dtype=np.float64)
    if piece.shape != ids.shape:
        raise ValueError(f"the piece is {piece.shape} but the box is {ids.shape}")
    person = ids == label
    if not person.any():
        return height
    sub = height[y0:y1, x0:x1]
    free = (ids == 0) | person  # the edges between two such pixels take the piece's gradient
    ex, ey = edge_domain(person)
    ex[:, :-1] &= free[:, :-1] & free[:, 1:]
    ey[:-1] &= free[:-1] & free[1:]
    old_x, old_y = gradient(sub)
    new_x, new_y = gradient(piece)
    change = integrate_poisson_masked(np.where(ex, new_x - old_x, 0.0), np.where(ey, new_y - old_y, 0.0), person,
                                      rtol=rtol)
    out = height.copy()
    out[y0:y1, x0:x1] = np.where(person, np.maximum(sub + change, 0.0), sub)
    return out

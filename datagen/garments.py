"""Garment and hair geometry with folds, in numpy: shells cut from anny's proxies, displaced.

Every garment starts as part of one of anny's pose-following proxy shells (``helper-tights``
for tops, trousers and shoes, ``helper-skirt`` for skirts, dresses and coats, ``helper-hair``
for hair), subdivided so that it can carry folds, and pushed out along its posed normals by

    offset = base + ease(v) + folds(v) + ridges(v)

- ``ease``: how loose the garment is (metres), growing towards its free end where a garment
  flares (wide trousers, skirts);
- ``folds``: compression rings where the pose bends an elbow or a knee (amplitude grows with
  the bend), vertical drape folds on loose cloth growing below its support, and fine
  wrinkles (a few plane waves); all parametrised on the rest pose, so they stay on the cloth
  whatever the pose;
- ``ridges``: hems, cuffs, waistbands and collars as raised bands along the garment's
  boundary (distance along the surface).

This is the cheaper fallback the issue names to cloth simulation; the choice is argued in
``docs/datagen.md``. The displacement is geometry: it is in the depth pass and the target.
Pure numpy and scipy; deterministic given its ``rng``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph


@dataclass
class Shell:
    """A piece of surface: rest and posed vertex positions ``(N, 3)`` and triangles ``(F, 3)``."""

    rest: np.ndarray
    posed: np.ndarray
    faces: np.ndarray


def cut_shell(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> Shell:
    """The vertices that ``faces`` use, compacted, as a :class:`Shell`."""
    used = np.unique(faces)
    remap = np.full(len(rest), -1, np.int64)
    remap[used] = np.arange(len(used))
    return Shell(rest[used].astype(np.float64), posed[used].astype(np.float64), remap[faces].astype(np.int64))


def subdivide(shell: Shell, levels: int = 1) -> Shell:
    """Midpoint subdivision (each triangle into four), rest and posed positions alike."""
    for _ in range(levels):
        faces = shell.faces
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        count = len(shell.rest)
        mid = lambda points: (points[unique[:, 0]] + points[unique[:, 1]]) / 2  # noqa: E731
        rest, posed = np.concatenate([shell.rest, mid(shell.rest)]), np.concatenate([shell.posed, mid(shell.posed)])
        f = len(faces)
        ab, bc, ca = (count + inverse[k * f:(k + 1) * f] for k in range(3))
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        new = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                              np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
        shell = Shell(rest, posed, new)
    return shell


OUTLINE_SMOOTHING = 20  # Laplacian iterations along a shell's open edges


def smooth(shell: Shell, iterations: int = 4) -> Shell:
    """Taubin smoothing (lambda 0.5, mu -0.53) of the posed positions: rounds a coarse proxy
    after subdivision without shrinking it, and straightens its open edges' staircases
    (:func:`_smooth_outline`); the rest positions (for fold fields) stay."""
    faces = shell.faces
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    n = len(shell.posed)
    adjacency = scipy.sparse.coo_matrix(
        (np.ones(len(edges) * 2), (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])), shape=(n, n)
    ).tocsr()
    adjacency.data[:] = 1.0
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    posed = shell.posed.copy()
    for _ in range(iterations):
        for factor in (0.5, -0.53):
            posed = posed + factor * (adjacency @ posed / np.maximum(degree, 1)[:, None] - posed)
    return Shell(shell.rest, _smooth_outline(posed, faces), faces)


def _smooth_outline(posed: np.ndarray, faces: np.ndarray, iterations: int = OUTLINE_SMOOTHING) -> np.ndarray:
    """The shell's open edges (a neckline, a hairline, a beard's edge) smoothed along
    themselves: cut along the body's triangles they are staircases, which the height
    targets would keep as jagged steps. Laplacian smoothing (lambda 0.5) of each boundary
    loop's vertices over their two neighbours on the loop: teeth of up to about eight edges
    go, the loop itself draws in by a fraction of an edge; the rest of the shell stays."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    if not len(boundary):
        return posed
    n = len(posed)
    adjacency = scipy.sparse.coo_matrix(
        (np.ones(len(boundary) * 2), (np.r_[boundary[:, 0], boundary[:, 1]], np.r_[boundary[:, 1], boundary[:, 0]])),
        shape=(n, n)).tocsr()
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    on_loop = degree == 2  # a vertex where two loops touch keeps its place
    posed = posed.copy()
    for _ in range(iterations):
        mean = adjacency @ posed / np.maximum(degree, 1)[:, None]
        posed[on_loop] += 0.5 * (mean[on_loop] - posed[on_loop])
    return posed


def ring_level(heights: np.ndarray, wanted: float, *, gap: float = 0.01) -> float:
    """The lowest height of the ring of vertices (heights within ``gap`` of each other) nearest
    below ``wanted``: cutting a proxy there gives a clean, level hem instead of a jagged one."""
    levels = np.unique(np.round(heights, 4))
    starts = levels[np.r_[True, np.diff(levels) > gap]]
    below = starts[starts <= wanted]
    return float(below.max() if len(below) else starts.min())


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals ``(N, 3)``."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    face_normals = np.cross(b - a, c - a)
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def boundary_distance(shell: Shell, *, limit: float, where=None) -> np.ndarray:
    """Distance along the rest surface to the nearest boundary vertex (``inf`` beyond ``limit``).

    ``where``: optional ``(N,)`` bool; only boundary vertices where it holds count.
    """
    faces = shell.faces
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = np.zeros(len(shell.rest), bool)
    boundary[unique[counts == 1].ravel()] = True
    if where is not None:
        boundary &= where
    if not boundary.any():
        return np.full(len(shell.rest), np.inf)
    lengths = np.linalg.norm(shell.rest[unique[:, 0]] - shell.rest[unique[:, 1]], axis=1)
    n = len(shell.rest)
    graph = scipy.sparse.coo_matrix((lengths, (unique[:, 0], unique[:, 1])), shape=(n, n)).tocsr()
    return scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=np.nonzero(boundary)[0], limit=limit,
                                         min_only=True)


def band(distance: np.ndarray, width: float) -> np.ndarray:
    """1 on a boundary, falling smoothly to 0 at ``width`` from it (a raised hem or collar)."""
    t = np.clip(distance / width, 0.0, 1.0)
    return 1.0 - t * t * (3 - 2 * t)


def ring_folds(rest: np.ndarray, joint: np.ndarray, axis_end: np.ndarray, *, wavelength: float, reach: float,
               phase: float) -> np.ndarray:
    """Compression rings around a joint: ``sin(2 pi s / wavelength)`` fading over ``reach`` along the limb."""
    axis = axis_end - joint
    axis = axis / np.linalg.norm(axis)
    s = (rest - joint) @ axis
    return np.sin(2 * np.pi * s / wavelength + phase) * np.exp(-(s / reach) ** 2)


def drape_folds(rest: np.ndarray, centre: np.ndarray, axis: np.ndarray, *, count: float, phase: float,
                start: float, length: float) -> np.ndarray:
    """Folds along ``axis`` (from ``centre`` towards the free end): ``sin(count theta)``, growing
    from 0 at ``start`` to 1 at ``start + length`` along the axis."""
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    d = rest - centre
    theta = np.arctan2(d @ w, d @ u)
    along = d @ axis
    ramp = np.clip((along - start) / max(length, 1e-6), 0.0, 1.0)
    return np.sin(count * theta + phase) * ramp


def wrinkles(rest: np.ndarray, rng: np.random.Generator, *, waves: int = 6, wavelength=(0.05, 0.15)) -> np.ndarray:
    """A sum of plane waves over the rest surface, normalised to about [-1, 1]."""
    out = np.zeros(len(rest))
    for _ in range(waves):
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        out += np.sin(2 * np.pi * (rest @ direction) / rng.uniform(*wavelength) + rng.uniform(0, 2 * np.pi))
    return out / np.sqrt(waves)


def displaced(shell: Shell, offset: np.ndarray) -> np.ndarray:
    """Posed vertices pushed out along their posed normals by ``offset`` (metres)."""
    return shell.posed + offset[:, None] * vertex_normals(shell.posed, shell.faces)


def hair_mass(rest_points: np.ndarray, thickness: np.ndarray, *, exclude=None, voxel_m: float = 0.004,
              smoothing: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """A closed, smooth volume around a hair proxy: ``(vertices (N, 3), faces (F, 3))``, rest frame.

    anny's hair proxy is a set of cards with gaps between them; displaced, they stay strips
    whose edges zig-zag in the depth. Here every point of the proxy claims the space within
    its ``thickness`` (metres, per point), the claims are joined on a voxel grid, smoothed
    (a Gaussian of ``smoothing`` voxels) and meshed at half occupancy (marching cubes), which
    gives one mass without gaps or card edges. ``exclude(points) -> bool`` removes space
    (the face opening). Marching cubes closes the surface where the grid's margin leaves
    room, so the mass is watertight.

    Args:
        rest_points: ``(P, 3)`` points sampled on the proxy, metres.
        thickness: ``(P,)`` how far from each point the hair reaches, metres.
    """
    from scipy.ndimage import gaussian_filter
    from scipy.spatial import cKDTree
    from skimage.measure import marching_cubes

    margin = float(thickness.max()) + 4 * voxel_m
    low = rest_points.min(axis=0) - margin
    shape = np.ceil((rest_points.max(axis=0) + margin - low) / voxel_m).astype(int) + 1
    axes = [low[k] + voxel_m * np.arange(shape[k]) for k in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    distance, nearest = cKDTree(rest_points).query(centres, distance_upper_bound=margin)
    inside = np.zeros(len(centres), bool)
    found = np.isfinite(distance)
    inside[found] = distance[found] <= thickness[nearest[found]]
    if exclude is not None:
        inside &= ~exclude(centres)
    field = gaussian_filter(inside.reshape(shape).astype(np.float32), smoothing)
    field[[0, -1], :, :] = field[:, [0, -1], :] = field[:, :, [0, -1]] = 0.0  # closed at the grid's edge
    vertices, faces, _, _ = marching_cubes(field, level=0.5, spacing=(voxel_m,) * 3)
    # marching_cubes orients faces towards lower values with this library's convention: flip
    # them so that normals point out of the mass.
    return (vertices + low).astype(np.float64), faces[:, ::-1].astype(np.int64)

"""Height field to a watertight solid for milling or printing, and its export through trimesh.

The solid is the relief surface on top, four side walls and a flat base at ``z = 0``, in
millimetres. ``x`` runs along image columns, ``y`` up the image (row 0 is the far ``y``
edge), so the mesh seen from above (+z) looks like the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from relief.core.resample import shrink_area
from relief.triangulate import adaptive_triangulation

MESH_FORMATS = ("stl", "obj", "ply", "3mf", "glb")


@dataclass(frozen=True)
class SolidSize:
    """The physical size of a relief solid, millimetres.

    Attributes:
        width_mm: extent along image columns.
        height_mm: extent along image rows.
        relief_depth_mm: span of the relief surface from its lowest to its highest point.
        base_mm: thickness of the solid below the lowest point of the relief.
    """

    width_mm: float
    height_mm: float
    relief_depth_mm: float
    base_mm: float


def solid_size(shape: tuple[int, int], *, long_side_mm: float | None = None, width_mm: float | None = None,
               relief_depth_mm: float, base_mm: float) -> SolidSize:
    """The size of a solid for a ``(H, W)`` height map, given its long side or its width."""
    if (long_side_mm is None) == (width_mm is None):
        raise ValueError("give exactly one of long_side_mm and width_mm")
    rows, cols = shape
    if rows < 2 or cols < 2:
        raise ValueError(f"a height map needs at least 2x2 pixels, got {rows}x{cols}")
    # Vertices sit on pixel centres, so the extent spans (n - 1) pixel steps.
    if width_mm is None:
        step = long_side_mm / (max(rows, cols) - 1)
    else:
        step = width_mm / (cols - 1)
    for name, value in (("size", step), ("relief depth", relief_depth_mm), ("base thickness", base_mm)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    return SolidSize(step * (cols - 1), step * (rows - 1), relief_depth_mm, base_mm)


# The default vertical error bound of adaptive meshes, mm: below what printers (25-100 um
# layers) and most CNC finishing passes resolve.
DEFAULT_MAX_ERROR_MM = 0.01


def solid_top(relief: np.ndarray, size: SolidSize, *, engrave: bool = False) -> np.ndarray:
    """The solid's top surface over each pixel, ``(H, W)`` float64 mm above its base plane:
    ``relief`` (any unit) scaled to span ``size.relief_depth_mm``, on ``size.base_mm`` of base;
    engraved, turned upside down into the block. ValueError for a bad relief."""
    relief = np.asarray(relief, dtype=np.float64)
    if relief.ndim != 2 or min(relief.shape) < 2:
        raise ValueError(f"relief must be a 2-D array of at least 2x2, got shape {relief.shape}")
    if not np.isfinite(relief).all():
        raise ValueError("relief contains NaN or infinite values")
    top = relief - relief.min()
    span = top.max()
    top = top * (size.relief_depth_mm / span) if span > 0 else top
    if engrave:
        # Sunk: the lowest relief level (the background) is the block's top face and the
        # subject is cut down into it, deepest where the relief is highest.
        top = size.relief_depth_mm - top
    return top + size.base_mm


def relief_solid(relief: np.ndarray, size: SolidSize, *, engrave: bool = False,
                 max_triangles: int | None = None, method: str = "adaptive",
                 max_error_mm: float = DEFAULT_MAX_ERROR_MM) -> trimesh.Trimesh:
    """A watertight, outward-oriented solid whose top is the relief.

    Args:
        relief: ``(H, W)`` relief, any unit; it is rescaled so that its span is
            ``size.relief_depth_mm``.
        size: the physical size, from :func:`solid_size`.
        engrave: False raises the relief above the base (emboss); True sinks it into a
            block of thickness ``base + depth`` whose top is at the background level.
        max_triangles: budget for the whole solid; None: the top is the full pixel grid
            (one vertex per pixel), whatever ``method`` says.
        method: ``adaptive``: the top is Delatin's triangulation (greedy insertion, the
            method terrain tools use), refined until no pixel centre is more than
            ``max_error_mm`` from it or the budget is spent, so flat background is a few
            large triangles joined without gaps to the fine ones of the people. ``grid``:
            a regular grid as fine as the budget allows (the relief resampled by area);
            a budget the full grid meets keeps the full grid.
        max_error_mm: the adaptive top's vertical error bound, mm.
    Returns:
        A ``trimesh.Trimesh`` in millimetres with its lowest face at ``z = 0``; its
        ``metadata["max_error_mm"]`` is the largest vertical distance of a pixel centre from
        the top surface (0 for the full grid, None for a coarser grid).
    """
    return solid_on_top(solid_top(relief, size, engrave=engrave), size, max_triangles=max_triangles, method=method,
                        max_error_mm=max_error_mm)


def solid_on_top(z_top: np.ndarray, size: SolidSize, *, max_triangles: int | None = None, method: str = "adaptive",
                 max_error_mm: float = DEFAULT_MAX_ERROR_MM, triangulation=None) -> trimesh.Trimesh:
    """:func:`relief_solid` of a top already worked out by :func:`solid_top` (``(H, W)`` mm).

    ``triangulation``: for the adaptive top, a future (anything with ``result()``) of
    :func:`relief.triangulate.adaptive_triangulation` of ``z_top`` with this budget and
    error, started beforehand (in a worker process,
    :class:`relief.triangulate.TriangulationWorker`); None: worked out here.
    """
    if method not in ("adaptive", "grid"):
        raise ValueError(f"mesh method must be adaptive or grid, got {method!r}")
    if not (np.isfinite(max_error_mm) and max_error_mm > 0):
        raise ValueError(f"the mesh error bound must be above 0 mm, got {max_error_mm}")
    rows, cols = z_top.shape
    error = 0.0
    if max_triangles is not None and method == "grid" and _grid_triangles(rows, cols) > max_triangles:
        z_top = _coarser_grid(z_top, max_triangles)
        rows_idx, cols_idx, faces = _grid_triangulation(*z_top.shape)
        boundary = _grid_boundary(*z_top.shape)
        error = None  # resampled: the coarser grid does not pass through the pixel centres
    elif max_triangles is not None and method == "adaptive":
        rows_idx, cols_idx, faces, error = triangulation.result() if triangulation is not None else \
            adaptive_triangulation(z_top, max_triangles, max_error_mm)
        boundary = _boundary_loop(faces)
    else:
        rows_idx, cols_idx, faces = _grid_triangulation(rows, cols)
        boundary = _grid_boundary(rows, cols)
    # Steps along x and y apart, so that the solid spans exactly the stated size even when
    # a coarser grid cannot keep the photo's aspect ratio to the pixel.
    grid_rows, grid_cols = z_top.shape
    x = cols_idx * (size.width_mm / (grid_cols - 1))
    y = (grid_rows - 1 - rows_idx) * (size.height_mm / (grid_rows - 1))
    mesh = _close_solid(np.column_stack([x, y, z_top[rows_idx, cols_idx]]), faces, boundary)
    mesh.metadata["max_error_mm"] = error
    return mesh


def export_mesh(mesh: trimesh.Trimesh, file_type: str) -> bytes:
    """The mesh as file bytes: binary STL, OBJ, binary PLY or 3MF in millimetres, or GLB
    (binary glTF 2.0 with vertex normals) in metres, the unit the glTF specification
    fixes, so that Blender and three.js show the true size."""
    if file_type not in MESH_FORMATS:
        raise ValueError(f"unknown mesh format {file_type!r}; choose from {', '.join(MESH_FORMATS)}")
    if file_type == "ply":
        return mesh.export(file_type="ply", encoding="binary")
    if file_type == "3mf":
        return _threemf(mesh)
    if file_type == "stl":
        return _binary_stl(mesh)
    if file_type == "glb":
        # Scaled to metres; vertices split where faces meet at more than 30 degrees (the
        # outline, the walls), so that a viewer's smooth shading does not smear a wall's
        # normal across the flat background's large triangles. Merged by position (as a
        # slicer or trimesh does) it is the STL's watertight body again.
        metres = trimesh.Trimesh(vertices=np.asarray(mesh.vertices) * 1e-3, faces=mesh.faces, process=False)
        shaded = trimesh.graph.smooth_shade(metres, angle=np.radians(30.0))
        return trimesh.Scene(shaded).export(file_type="glb", include_normals=True)
    data = mesh.export(file_type=file_type)
    return data.encode() if isinstance(data, str) else data


def _binary_stl(mesh: trimesh.Trimesh) -> bytes:
    """Binary STL: an 80-byte header, the facet count, and per facet its normal and three
    vertices as float32. The normals are worked out in float32 from the stored vertices, as
    checkers and slicers (admesh, PrusaSlicer) recompute them, so that they agree even on
    the thin slivers a boolean leaves (float64 normals can differ there)."""
    corners = np.asarray(mesh.vertices, dtype=np.float32)[np.asarray(mesh.faces)]  # (F, 3, 3)
    # As admesh does it: the edges in float32, their cross product in float64 rounded to
    # float32, normalised in float64.
    edges = (corners[:, 1] - corners[:, 0]).astype(np.float64), (corners[:, 2] - corners[:, 0]).astype(np.float64)
    normals = np.cross(*edges).astype(np.float32).astype(np.float64)
    length = np.sqrt((normals * normals).sum(axis=1))
    normals = np.where(length[:, None] > 1e-12, normals / np.maximum(length, 1e-30)[:, None], 0.0)
    record = np.zeros(len(corners), dtype=[("normal", "<f4", 3), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    record["normal"], record["corners"] = normals, corners
    # NUL-padded: tools print the header as a C string.
    header = b"photo2relief binary STL, millimetres".ljust(80, b"\0")
    return header + np.uint32(len(corners)).tobytes() + record.tobytes()


# The three parts of a 3MF package (3MF Core Specification 1.3, chapter 2): content types,
# the relationship naming the model part, and the model.
_3MF_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>\n')
_3MF_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>\n')


def _threemf(mesh: trimesh.Trimesh) -> bytes:
    """A 3MF package holding ``mesh`` as one object, in millimetres.

    Written here rather than by trimesh because trimesh builds one XML element per vertex
    and triangle in Python (0.56 s for 74 k triangles against 0.01 s for its STL); formatting
    all coordinates in one operation makes the 3MF about as fast as the STL.
    """
    import io
    import zipfile

    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    # 0.1 micron: finer than any machine, and the round trip keeps the solid watertight
    # because shared vertices are written once.
    vertex_xml = ('<vertex x="%.4f" y="%.4f" z="%.4f"/>' * len(vertices)) % tuple(vertices.ravel())
    triangle_xml = ('<triangle v1="%d" v2="%d" v3="%d"/>' * len(faces)) % tuple(faces.ravel().tolist())
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<model unit="millimeter" xml:lang="en-US" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             '<resources><object id="1" type="model"><mesh><vertices>' + vertex_xml + '</vertices><triangles>'
             + triangle_xml + '</triangles></mesh></object></resources><build><item objectid="1"/></build></model>\n')
    buffer = io.BytesIO()
    # Level 1: most of deflate's size gain on this repetitive XML for a fraction of its time.
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as package:
        # A fixed date on every entry (the zip format's earliest), so that the same mesh
        # gives the same file bytes whenever it is written.
        for name, data in (("[Content_Types].xml", _3MF_CONTENT_TYPES), ("_rels/.rels", _3MF_RELS),
                           ("3D/3dmodel.model", model)):
            package.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), data,
                             compress_type=zipfile.ZIP_DEFLATED, compresslevel=1)
    return buffer.getvalue()


def _grid_triangles(rows: int, cols: int) -> int:
    """Triangles of the full-grid solid: the top, and three per boundary vertex."""
    return 2 * (rows - 1) * (cols - 1) + 3 * 2 * (rows + cols - 2)


def _coarser_grid(z_top: np.ndarray, max_triangles: int) -> np.ndarray:
    """The surface resampled (by area) to the finest grid within the budget, of about the same
    aspect ratio."""
    rows, cols = z_top.shape
    factor = np.sqrt(_grid_triangles(rows, cols) / max_triangles)
    while True:
        new_cols = max(2, int(cols / factor))
        new_rows = max(2, int(round(new_cols * (rows - 1) / (cols - 1))) + 1)
        if _grid_triangles(new_rows, new_cols) <= max_triangles or new_cols == 2:
            break
        factor *= 1.01
    return shrink_area(z_top, (new_cols, new_rows)).astype(np.float64)


def _grid_triangulation(rows: int, cols: int):
    """Every pixel centre a vertex, two triangles per grid cell, counter-clockwise from +z."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    idx = np.arange(rows * cols).reshape(rows, cols)
    a = idx[:-1, :-1].ravel()  # upper-left in the image, so higher y
    b = idx[:-1, 1:].ravel()
    d = idx[1:, :-1].ravel()
    e = idx[1:, 1:].ravel()
    # y grows up the image, so (d, e, b) is counter-clockwise seen from above.
    faces = np.concatenate([np.column_stack([d, e, b]), np.column_stack([d, b, a])])
    return r, c, faces


def _close_solid(top_vertices: np.ndarray, top_faces: np.ndarray, boundary: np.ndarray) -> trimesh.Trimesh:
    """Add side walls and a flat base under a height-field surface spanning the full rectangle.

    ``boundary`` lists the surface's boundary vertices in the direction of its faces' edges.
    """
    n_top = len(top_vertices)
    base = top_vertices[boundary].copy()
    base[:, 2] = 0.0
    centre = np.array([[top_vertices[:, 0].max() / 2, top_vertices[:, 1].max() / 2, 0.0]])
    vertices = np.concatenate([top_vertices, base, centre])
    loop_top = boundary
    loop_base = n_top + np.arange(len(boundary))
    nxt = np.roll(np.arange(len(boundary)), -1)
    walls = np.concatenate([
        np.column_stack([loop_top, loop_base, loop_base[nxt]]),
        np.column_stack([loop_top, loop_base[nxt], loop_top[nxt]]),
    ])
    centre_idx = len(vertices) - 1
    # The rectangle is convex, so a fan from its centre triangulates any boundary loop.
    bottom = np.column_stack([np.full(len(boundary), centre_idx), loop_base[nxt], loop_base])
    faces = np.concatenate([top_faces, walls, bottom])
    # The top is counter-clockwise from above, so walls and base built along its boundary
    # face outwards too (the tests check winding and a positive volume).
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def _grid_boundary(rows: int, cols: int) -> np.ndarray:
    """The boundary of :func:`_grid_triangulation`, counter-clockwise seen from above."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    # y grows up the image: along the last row to the right, up the last column, back
    # along the first row, down the first column.
    return np.concatenate([idx[-1, :-1], idx[:0:-1, -1], idx[0, :0:-1], idx[:-1, 0]])


def _boundary_loop(faces: np.ndarray) -> np.ndarray:
    """The boundary vertices of a disc-shaped triangulation, in order along its directed edges."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    n = int(faces.max()) + 1
    keys = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    boundary_edges = edges[counts[inverse] == 1]
    following = np.full(n, -1, dtype=np.int64)
    following[boundary_edges[:, 0]] = boundary_edges[:, 1]
    start = int(boundary_edges[0, 0])
    loop = [start]
    current = int(following[start])
    while current != start:
        if current < 0 or len(loop) > len(boundary_edges):
            raise RuntimeError("the surface boundary is not a single loop")
        loop.append(current)
        current = int(following[current])
    if len(loop) != len(boundary_edges):
        raise RuntimeError("the surface boundary is not a single loop")
    return np.array(loop, dtype=np.int64)

"""A relief solid made into a plaque: the outline's shape, a raised frame, hangers in the
back and a cylindrical bend, by manifold3d's exact booleans (trimesh's boolean engine).

Coordinates are those of :mod:`relief.mesh`: millimetres, ``x`` along the picture's columns,
``y`` up the picture, the back of the base at ``z = 0``. The picture (the relief solid) fills
the plaque's rectangle less the frame; shapes are inscribed in the plaque's rectangle (a
circle's diameter is its short side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

SHAPES = ("rectangle", "rounded", "oval", "circle")
HANGS = ("none", "keyhole", "holes")

# A keyhole hanger for a common 4 mm wood screw (head about 8 mm across, 3 mm high): the
# head enters the round opening, the plaque slides down, and the head sits behind a lip
# above the narrow slot. Sizes in mm, with 1 mm clearance on the head.
KEYHOLE_HEAD_MM = 9.0
KEYHOLE_SLOT_MM = 5.0  # the shank's slot, narrower than the head
KEYHOLE_TRAVEL_MM = 10.0  # how far the head slides up behind the lip
KEYHOLE_LIP_MM = 1.5  # the lip's thickness: two or three printed layers, a mill's light pass
KEYHOLE_HEAD_SPACE_MM = 3.0
# Two blind holes for picture pins or nail heads.
HOLE_MM = 5.0
HOLE_MIN_DEPTH_MM = 2.0
HOLE_MAX_DEPTH_MM = 6.0
# What a hanger leaves above its pocket, so that it does not show through the relief.
ROOF_MM = 1.0
# A hanger's pocket keeps this far from the plaque's outline.
HANGER_MARGIN_MM = 3.0
# The frame reaches this far into the picture, so that the two overlap and join into one body
# instead of touching along a face (coplanar faces are where booleans are fragile).
JOIN_OVERLAP_MM = 0.01
# A bend leaves this share of the full turn open, so that the plaque's ends never touch.
MAX_BEND_TURN = 0.95
# The booleans' results are simplified by this much: where the frame's circle cuts the
# picture's triangles it leaves slivers a few nanometres high, whose normals the STL's
# float32 coordinates (6e-6 mm apart at 100 mm) no longer fix, and which a slicer's check
# (admesh) counts as normals to fix. A tenth of a micrometre stays far below the mesh's own
# 0.01 mm and above float32's step on a plaque up to a metre long.
SLIVER_MM = 1e-4


class PlaqueError(ValueError):
    """A plaque option that cannot be made for this relief, in one line with the fix."""


def keyhole_depth_mm() -> float:
    """The keyhole pocket's depth into the back, mm."""
    return KEYHOLE_LIP_MM + KEYHOLE_HEAD_SPACE_MM


def thickness_needed_mm(hang: str) -> float:
    """The least thickness (mm) under the background that ``hang`` needs, 0 for none."""
    if hang == "keyhole":
        return keyhole_depth_mm() + ROOF_MM
    if hang == "holes":
        return HOLE_MIN_DEPTH_MM + ROOF_MM
    return 0.0


@dataclass(frozen=True)
class PlaqueShape:
    """The plaque's parts beyond the relief solid (sizes in mm).

    Attributes:
        shape: ``rectangle``, ``rounded`` (corners of radius ``corner_mm``), ``oval`` or
            ``circle``, inscribed in the plaque's rectangle.
        corner_mm: the rounded shape's corner radius (capped at half the short side).
        frame_mm: width of the raised frame along the outline; 0 for none.
        frame_top_mm: height of the frame's top above the back.
        hang: ``none``, ``keyhole`` or ``holes`` in the back.
        hang_depth_mm: the thickness available under the hangers (the background's).
        bend_mm: radius of a cylindrical bend about the picture's vertical axis; positive:
            convex (the relief outwards, as on a mug), negative: concave (inwards, as in a
            lamp shade), 0: flat.
        tolerance_mm: largest distance of the curved outlines' and the bend's facets from
            the true curve.
    """

    shape: str = "rectangle"
    corner_mm: float = 10.0
    frame_mm: float = 0.0
    frame_top_mm: float = 0.0
    hang: str = "none"
    hang_depth_mm: float = 0.0
    bend_mm: float = 0.0
    tolerance_mm: float = 0.01

    @property
    def plain(self) -> bool:
        """True when the plaque is the relief solid as it is."""
        return self.shape == "rectangle" and self.frame_mm == 0 and self.hang == "none" and self.bend_mm == 0


def make_plaque(picture: trimesh.Trimesh, width_mm: float, height_mm: float, plaque: PlaqueShape) -> trimesh.Trimesh:
    """The plaque around ``picture``, one watertight body.

    Args:
        picture: the relief solid of :func:`relief.mesh.relief_solid`, spanning
            ``[0, width_mm - 2 frame] x [0, height_mm - 2 frame]``, back at ``z = 0``.
        width_mm / height_mm: the plaque's rectangle, frame included.
        plaque: the parts to add.
    Returns:
        The plaque in millimetres, its lowest point at ``z = 0`` and, when flat, its
        rectangle at ``[0, width_mm] x [0, height_mm]``.
    Raises:
        PlaqueError: a hanger that does not fit, a bend that wraps past a turn.
    """
    import manifold3d

    if plaque.plain:
        return picture
    frame = plaque.frame_mm
    body = _manifold(picture).translate((frame, frame, 0.0))
    outer = _outline(plaque.shape, width_mm, height_mm, plaque.corner_mm, plaque.tolerance_mm)
    tall = float(max(picture.bounds[1][2], plaque.frame_top_mm)) + 2.0
    if frame > 0:
        inner = outer.offset(-frame, manifold3d.JoinType.Round, quality=_segments(frame, plaque.tolerance_mm))
        if inner.is_empty():
            raise PlaqueError(f"a {frame:g} mm frame leaves no picture on a {width_mm:g} x {height_mm:g} mm plaque; "
                              "give a narrower --frame-mm")
        ring = outer - inner.offset(-JOIN_OVERLAP_MM, manifold3d.JoinType.Miter)
        body = (body ^ _prism(inner, -1.0, tall)) + _prism(ring, 0.0, plaque.frame_top_mm)
    elif plaque.shape != "rectangle":
        body = body ^ _prism(outer, -1.0, tall)
    if plaque.hang != "none":
        body = body - _hangers(plaque, outer, width_mm, height_mm)
    if plaque.bend_mm != 0:
        body = _bend(body, plaque, width_mm)
    mesh = _trimesh(body.simplify(SLIVER_MM))
    mesh.apply_translation((0.0, 0.0, -mesh.bounds[0][2]))
    return mesh


def picture_inside(plaque: PlaqueShape, width_mm: float, height_mm: float, shape: tuple[int, int]) -> np.ndarray:
    """The picture's pixels inside the plaque's outline (within its frame), ``(H, W)`` bool
    for a picture of ``shape`` filling the plaque's rectangle less the frame: the region a
    relief must sink into the base along (:func:`relief.core.compose.sink_frame_edges`)."""
    import manifold3d
    from PIL import Image, ImageDraw

    outline = _outline(plaque.shape, width_mm, height_mm, plaque.corner_mm, plaque.tolerance_mm)
    if plaque.frame_mm > 0:
        outline = outline.offset(-plaque.frame_mm, manifold3d.JoinType.Round)
    rows, cols = shape
    step_x = (width_mm - 2 * plaque.frame_mm) / (cols - 1)
    step_y = (height_mm - 2 * plaque.frame_mm) / (rows - 1)
    image = Image.new("1", (cols, rows), 0)
    draw = ImageDraw.Draw(image)
    for polygon in outline.to_polygons():
        polygon = np.asarray(polygon, np.float64)
        # Plaque millimetres (y up) to picture pixel centres (row 0 at the top).
        col = (polygon[:, 0] - plaque.frame_mm) / step_x
        row = (rows - 1) - (polygon[:, 1] - plaque.frame_mm) / step_y
        draw.polygon(list(zip(col.tolist(), row.tolist())), fill=1)
    return np.asarray(image, bool)


def _outline(shape: str, width: float, height: float, corner: float, tolerance: float):
    """The shape's outline inscribed in ``[0, width] x [0, height]``, a manifold3d CrossSection."""
    import manifold3d

    section = manifold3d.CrossSection
    if shape == "rectangle":
        return section.square((width, height))
    if shape == "rounded":
        radius = min(corner, width / 2, height / 2) * (1 - 1e-6)
        core = section.square((width - 2 * radius, height - 2 * radius)).translate((radius, radius))
        return core.offset(radius, manifold3d.JoinType.Round, quality=_segments(radius, tolerance))
    if shape == "oval":
        radius = max(width, height) / 2
        unit = section.circle(1.0, _segments(radius, tolerance))
        return unit.scale((width / 2, height / 2)).translate((width / 2, height / 2))
    if shape == "circle":
        radius = min(width, height) / 2
        return section.circle(radius, _segments(radius, tolerance)).translate((width / 2, height / 2))
    raise ValueError(f"plaque shape must be one of {', '.join(SHAPES)}, got {shape!r}")


def _segments(radius: float, tolerance: float) -> int:
    """Facets of a full circle of ``radius`` whose chords stay within ``tolerance`` of it."""
    if radius <= tolerance:
        return 8
    return max(32, math.ceil(math.pi / math.acos(1 - tolerance / radius)))


def _prism(section, bottom: float, top: float):
    return section.extrude(top - bottom).translate((0.0, 0.0, bottom))


def _hangers(plaque: PlaqueShape, outer, width: float, height: float):
    """The pockets to cut from the back: one keyhole or two holes, near the top, centred."""
    import manifold3d

    section = manifold3d.CrossSection
    x0, y0, x1, y1 = outer.bounds()
    cx, top = (x0 + x1) / 2, y1 - 0.25 * (y1 - y0)
    tolerance = plaque.tolerance_mm
    if plaque.hang == "keyhole":
        head = KEYHOLE_HEAD_MM / 2
        entry = section.circle(head, _segments(head, tolerance)).translate((cx, top - KEYHOLE_TRAVEL_MM))
        slot = _stadium(cx, top - KEYHOLE_TRAVEL_MM, top, KEYHOLE_SLOT_MM / 2, tolerance)
        behind = _stadium(cx, top - KEYHOLE_TRAVEL_MM, top, head, tolerance)
        pockets = [(entry + slot, -1.0, KEYHOLE_LIP_MM + 1e-3), (behind, KEYHOLE_LIP_MM, keyhole_depth_mm())]
        footprint = behind
    else:
        depth = min(HOLE_MAX_DEPTH_MM, plaque.hang_depth_mm - ROOF_MM)
        spread = 0.25 * (x1 - x0)
        radius = HOLE_MM / 2
        footprint = section.batch_boolean([section.circle(radius, _segments(radius, tolerance)).translate((x, top))
                                           for x in (cx - spread, cx + spread)], manifold3d.OpType.Add)
        pockets = [(footprint, -1.0, depth)]
    inside = outer.offset(-HANGER_MARGIN_MM, manifold3d.JoinType.Round)
    if (footprint - inside).area() > 1e-6:
        raise PlaqueError(f"--hang {plaque.hang} does not fit on a {width:g} x {height:g} mm plaque "
                          f"({HANGER_MARGIN_MM:g} mm from the edge); make the plaque larger or give --hang none")
    return manifold3d.Manifold.batch_boolean([_prism(s, bottom, top_z) for s, bottom, top_z in pockets],
                                             manifold3d.OpType.Add)


def _stadium(cx: float, y_low: float, y_high: float, radius: float, tolerance: float):
    """A slot of half-width ``radius`` from ``y_low`` to ``y_high`` with round ends."""
    import manifold3d

    circle = manifold3d.CrossSection.circle(radius, _segments(radius, tolerance))
    return manifold3d.CrossSection.batch_hull([circle.translate((cx, y_low)), circle.translate((cx, y_high))])


def _bend(body, plaque: PlaqueShape, width: float):
    """``body`` wrapped about a vertical axis: the back on a cylinder of radius ``|bend_mm|``,
    heights kept along the cylinder's normal."""
    radius = abs(plaque.bend_mm)
    thickness = body.bounding_box()[5]
    if width / radius > MAX_BEND_TURN * 2 * math.pi:
        least = width / (MAX_BEND_TURN * 2 * math.pi)
        raise PlaqueError(f"a {width:g} mm wide plaque wraps past a full turn of a {radius:g} mm radius; "
                          f"give a --bend-mm of at least {math.ceil(least):d} mm")
    if plaque.bend_mm < 0 and radius <= thickness:
        raise PlaqueError(f"a concave bend of {radius:g} mm is tighter than the plaque is thick "
                          f"({thickness:g} mm); give a --bend-mm below {-math.ceil(thickness + 1):d}")
    # Facets short enough that each chord stays within the tolerance of the cylinder.
    body = body.refine_to_length(math.sqrt(8 * radius * plaque.tolerance_mm))
    centre = width / 2
    convex = plaque.bend_mm > 0

    def wrap(points: np.ndarray) -> np.ndarray:
        angle = (points[:, 0] - centre) / radius
        r = radius + points[:, 2] if convex else radius - points[:, 2]
        x = centre + r * np.sin(angle)
        z = r * np.cos(angle) - radius if convex else radius - r * np.cos(angle)
        return np.column_stack([x, points[:, 1], z])

    return body.warp_batch(wrap)


def _manifold(mesh: trimesh.Trimesh):
    import manifold3d

    solid = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.asarray(mesh.vertices, dtype=np.float64),
                                                  tri_verts=np.asarray(mesh.faces, dtype=np.uint64)))
    if solid.status() != manifold3d.Error.NoError:
        raise RuntimeError(f"the relief solid is not a closed manifold ({solid.status()})")
    return solid


def _trimesh(solid) -> trimesh.Trimesh:
    import manifold3d

    if solid.status() != manifold3d.Error.NoError or solid.is_empty():
        raise RuntimeError(f"the plaque could not be made ({solid.status()})")
    out = solid.to_mesh64()
    return trimesh.Trimesh(vertices=np.asarray(out.vert_properties)[:, :3], faces=np.asarray(out.tri_verts),
                           process=False)

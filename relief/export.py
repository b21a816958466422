"""Writing a finished relief in the formats users ask for: height maps, preview, meshes.

Shared by ``relief-from-depth`` and ``relief-predict`` so both give the same files.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from relief.atomic import write_bytes_atomic
from relief.core import scale_relief, shade
from relief.core.compose import draft_edges, sink_frame_edges
from relief.io import write_grey_png, write_height_exr, write_height_png16
from relief.mesh import DEFAULT_MAX_ERROR_MM, MESH_FORMATS, export_mesh, solid_on_top, solid_size, solid_top
from relief.plaque import (
    HANGS,
    SHAPES,
    PlaqueShape,
    keyhole_depth_mm,
    make_plaque,
    picture_inside,
    thickness_needed_mm,
)
from relief.settings import SettingError, check, setting, settings

IMAGE_FORMATS = ("exr", "png", "preview")
# The smallest triangle budget a mesh can keep: a solid needs its sides and bottom too.
MIN_TRIANGLES = 1000
# The largest: about 2 GB of STL, far past what a slicer or a mill's software opens.
MAX_TRIANGLES = 50_000_000
# Physical sizes above this (mm) are taken for a typo.
MAX_SIZE_MM = 10_000.0
# Along a curved plaque outline a cut person's last step into the base is this share of the
# picture's long side (the composition's --frame-fade default).
OUTLINE_FADE = 0.02
# Bends tighter than this radius (mm) are taken for a typo: no mug is that thin.
MIN_BEND_MM = 5.0
ALL_FORMATS = IMAGE_FORMATS + MESH_FORMATS
DEFAULT_FORMATS = ("exr", "png", "preview", "stl")


@dataclass(frozen=True)
class ExportOptions:
    """How a relief becomes files; each field describes itself (:mod:`relief.settings`).

    Attributes:
        formats: any of ``exr`` (float32 heights in mm), ``png`` (16-bit heights, 0 to the
            relief depth), ``preview`` (shaded 8-bit PNG), ``stl``, ``obj``, ``ply``, ``3mf``
            (millimetres), ``glb`` (metres, as glTF says). The height maps hold the picture;
            the meshes the whole plaque.
        long_side_mm / width_mm: the physical size; exactly one is set.
        relief_depth_mm: span of the relief surface.
        base_mm: solid thickness under the relief's lowest point.
        polarity: ``emboss`` (raised) or ``engrave`` (sunk into the block).
        edge_angle_deg: the outline's draft (:func:`relief.core.compose.draft_edges`), 0: a
            vertical wall.
        max_triangles: mesh triangle budget; None keeps one vertex per pixel.
        mesh_method: ``adaptive``: Delatin's triangulation within ``mesh_error_mm`` of every
            pixel (few large triangles on the flat background), or ``grid``: a regular grid
            as fine as the budget allows.
        mesh_error_mm: the adaptive mesh's vertical error bound, mm.
        light_azimuth_deg / light_elevation_deg: preview light, see :func:`relief.core.shade`.
        shape / corner_mm / frame_mm / frame_height_mm / hang / bend_mm: the plaque
            (:class:`relief.plaque.PlaqueShape`); the size is the plaque's, frame included.
    """

    formats: tuple[str, ...] = setting(DEFAULT_FORMATS, kind="formats", choices=ALL_FORMATS, web=False,
                                       help="Which files to write.")
    long_side_mm: float | None = setting(150.0, kind="float", flag="--size-mm", label="Size (long side)", unit="mm",
                                         low=0, low_open=True, high=MAX_SIZE_MM, optional=True,
                                         help="Long side of the relief.")
    width_mm: float | None = setting(None, kind="float", label="Width", unit="mm", low=0, low_open=True,
                                     high=MAX_SIZE_MM, optional=True, instead_of="long_side_mm",
                                     help="Width of the relief (instead of the long side).")
    relief_depth_mm: float = setting(5.0, kind="float", flag="--depth-mm", label="Relief depth", unit="mm", low=0,
                                     low_open=True, high=MAX_SIZE_MM, help="Relief depth.")
    base_mm: float = setting(3.0, kind="float", label="Base", unit="mm", low=0, high=MAX_SIZE_MM,
                             help="Base thickness under the lowest point.")
    polarity: str = setting("emboss", kind="choice", choices=("emboss", "engrave"),
                            help="emboss: the people stand out of the plate; engrave: they are sunk into it.")
    max_triangles: int | None = setting(2_000_000, kind="int", label="Triangle budget", low=MIN_TRIANGLES,
                                        high=MAX_TRIANGLES, optional=True, zero_is_none=True,
                                        help="Triangle budget per mesh; 0 for one vertex per pixel whatever the size.")
    mesh_method: str = setting("adaptive", kind="choice", choices=("adaptive", "grid"), label="Mesh",
                               help="adaptive: fine triangles where the relief bends, a few large ones on the flat "
                                    "background (within the mesh error); grid: a regular grid as fine as the "
                                    "triangle budget allows.")
    mesh_error_mm: float = setting(DEFAULT_MAX_ERROR_MM, kind="float", label="Mesh error", unit="mm", low=0,
                                   low_open=True, high=MAX_SIZE_MM,
                                   help="The adaptive mesh's largest vertical distance from the height map.")
    edge_angle_deg: float = setting(60.0, kind="float", flag="--edge-angle", label="Edge angle", unit="degrees",
                                    low=0, high=89,
                                    help="The persons' outline as a rounded edge rising at most this steeply from "
                                         "the base (a draft a tool or a print can make); 0: a vertical wall.")
    light_azimuth_deg: float = setting(315.0, kind="float", flag="--light-azimuth", label="Preview light from",
                                       unit="degrees", help="Where the preview's light comes from: clockwise from the "
                                                            "picture's top (315: the upper left).")
    light_elevation_deg: float = setting(30.0, kind="float", flag="--light-elevation", label="Preview light height",
                                         unit="degrees", low=0, low_open=True, high=90,
                                         help="Preview light height above the picture's plane.")

    shape: str = setting("rectangle", kind="choice", choices=SHAPES, label="Shape",
                         help="The plaque's outline, the relief cut to it: a circle's diameter is the short side.")
    corner_mm: float = setting(10.0, kind="float", label="Corner radius", unit="mm", low=0, high=MAX_SIZE_MM,
                               help="The rounded shape's corner radius.")
    frame_mm: float = setting(0.0, kind="float", label="Frame", unit="mm", low=0, high=MAX_SIZE_MM,
                              help="Width of a raised frame along the outline, inside the size; 0 for none.")
    frame_height_mm: float | None = setting(None, kind="float", label="Frame height", unit="mm", low=0,
                                            low_open=True, high=MAX_SIZE_MM, optional=True,
                                            default_text="the relief depth",
                                            help="The frame's height above the plaque's background.")
    hang: str = setting("none", kind="choice", choices=HANGS, label="Hanger",
                        help="In the back: a keyhole slot for a screw head or two holes for pins; none.")
    bend_mm: float = setting(0.0, kind="float", label="Bend radius", unit="mm", low=-MAX_SIZE_MM, high=MAX_SIZE_MM,
                             help="Wrap the plaque around a vertical cylinder of this radius: positive for the "
                                  "relief outwards (a mug), negative for inwards (a lamp shade); 0: flat.")

    def __post_init__(self):
        check(self)
        described = {s.name: s for s in settings(self)}
        if (self.long_side_mm is None) == (self.width_mm is None):
            raise SettingError(described["long_side_mm"], "or the width must be given: exactly one of them")
        if self.mesh_error_mm > self.relief_depth_mm:
            raise SettingError(described["mesh_error_mm"], "must be at most the relief depth "
                               f"({self.relief_depth_mm:g} mm)", self.mesh_error_mm)
        side = self.long_side_mm if self.long_side_mm is not None else self.width_mm
        if 2 * self.frame_mm >= side:
            raise SettingError(described["frame_mm"], f"leaves no picture on a {side:g} mm plaque; give less than "
                               f"half the size", self.frame_mm)
        needed = thickness_needed_mm(self.hang)
        if self.base_mm < needed:
            why = (f"the screw head's pocket is {keyhole_depth_mm():g} mm deep" if self.hang == "keyhole"
                   else "the holes need 2 mm")
            raise SettingError(described["hang"], f"{self.hang} needs a base of at least {needed:g} mm, got "
                               f"{self.base_mm:g} mm ({why}, with 1 mm above); give a base of {needed:g} mm or "
                               f"more, or another hanger")
        if self.bend_mm != 0 and abs(self.bend_mm) < MIN_BEND_MM:
            raise SettingError(described["bend_mm"], f"must be 0 (flat) or at least {MIN_BEND_MM:g} mm either way",
                               self.bend_mm)
        thickness = max(self.base_mm + self.relief_depth_mm, self.frame_top_above_back)
        if self.bend_mm < 0 and -self.bend_mm <= thickness:
            raise SettingError(described["bend_mm"], f"is a concave bend tighter than the plaque is thick "
                               f"({thickness:g} mm); give a radius beyond -{thickness:g}", self.bend_mm)

    @property
    def adaptive_mesh(self) -> bool:
        """Whether a mesh is asked for and its top is Delatin's (a triangulation to start early)."""
        return self.mesh_method == "adaptive" and self.max_triangles is not None and \
            any(fmt in MESH_FORMATS for fmt in self.formats)

    @property
    def frame_top_above_back(self) -> float:
        """The frame's top above the plaque's back, mm (0 without a frame)."""
        if self.frame_mm == 0:
            return 0.0
        background = self.base_mm + (self.relief_depth_mm if self.polarity == "engrave" else 0.0)
        return background + (self.frame_height_mm if self.frame_height_mm is not None else self.relief_depth_mm)

    def plaque(self) -> PlaqueShape:
        """The plaque's parts as :func:`relief.plaque.make_plaque` takes them."""
        return PlaqueShape(shape=self.shape, corner_mm=self.corner_mm, frame_mm=self.frame_mm,
                           frame_top_mm=self.frame_top_above_back, hang=self.hang, hang_depth_mm=self.base_mm,
                           bend_mm=self.bend_mm, tolerance_mm=self.mesh_error_mm)


@dataclass
class ExportReport:
    """What :func:`export_relief` wrote, with the physical figures.

    Sizes are millimetres rounded to 1 micron; with a mesh they are the mesh's own extent
    (``thickness_mm`` its height above the base plane). ``relief_top_mm`` is the picture's
    highest point above its lowest: ``relief_depth_mm``, or less where the drafted edges
    lowered every figure (small figures, :func:`relief.core.compose.draft_edges`).
    """

    files: dict[str, str] = field(default_factory=dict)
    width_mm: float = 0.0
    height_mm: float = 0.0
    relief_depth_mm: float = 0.0
    relief_top_mm: float = 0.0
    base_mm: float = 0.0
    thickness_mm: float = 0.0
    triangles: int | None = None
    mesh_method: str | None = None
    mesh_max_error_mm: float | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def export_relief(relief: np.ndarray, out_dir: str | Path, stem: str, options: ExportOptions,
                  triangulator=None) -> ExportReport:
    """Write ``relief`` (``(H, W)``, any unit, background at 0) in every requested format.

    The relief is scaled to ``options.relief_depth_mm`` first; height maps store
    millimetres above the relief's lowest level. Files are ``<stem>.relief.exr``,
    ``<stem>.relief.png``, ``<stem>.preview.png`` and ``<stem>.<mesh format>``, each written
    atomically. ``triangulator``: a :class:`relief.triangulate.TriangulationWorker` that
    triangulates the adaptive mesh's top while the height maps and the preview are written
    (the same mesh; None: one after the other, here).
    """
    out_dir = Path(out_dir)
    # The picture fills the plaque less its frame on every side.
    frame = options.frame_mm
    long_side = None if options.long_side_mm is None else options.long_side_mm - 2 * frame
    width = None if options.width_mm is None else options.width_mm - 2 * frame
    size = solid_size(relief.shape, long_side_mm=long_side, width_mm=width,
                      relief_depth_mm=options.relief_depth_mm, base_mm=options.base_mm)
    plaque_width, plaque_height = size.width_mm + 2 * frame, size.height_mm + 2 * frame
    report = ExportReport(width_mm=_micron(plaque_width), height_mm=_micron(plaque_height),
                          relief_depth_mm=_micron(size.relief_depth_mm), base_mm=_micron(size.base_mm),
                          thickness_mm=_micron(max(size.relief_depth_mm + size.base_mm, options.frame_top_above_back)))
    scaled = scale_relief(relief, options.relief_depth_mm)
    pixel_mm = size.width_mm / (relief.shape[1] - 1)
    if options.shape != "rectangle":
        # A curved outline is the plaque's frame: a person it cuts sinks into the base along
        # it, as at the photo's border (the composition's --frame-edges sink), instead of
        # standing as a cut wall.
        inside = picture_inside(options.plaque(), plaque_width, plaque_height, relief.shape)
        scaled = sink_frame_edges(scaled, scaled > 0, fade_px=OUTLINE_FADE * max(relief.shape), inside=inside)
    if options.edge_angle_deg > 0:
        scaled = draft_edges(scaled, relief > 0, pixel_mm=pixel_mm, angle_deg=options.edge_angle_deg)
    heights_mm = scaled - min(scaled.min(), 0.0)
    # Below relief_depth_mm where every figure is small: the drafted edges lower a figure
    # too narrow for its height rather than cut it to a tent.
    report.relief_top_mm = _micron(float(heights_mm.max()))
    attributes = {"units": "mm", "pixel_size": float(pixel_mm)}

    mesh_formats = [fmt for fmt in options.formats if fmt in MESH_FORMATS]
    # The mesh's top is the height map's, to the micrometre: the sinking and the drafted
    # edges may have lowered its highest point, and relief_solid would stretch the top
    # back to the full depth (0.4% on a portrait, beyond the adaptive mesh's error bound).
    span = float(np.ptp(heights_mm))
    solid = replace(size, relief_depth_mm=span) if span > 0 else size
    top = solid_top(heights_mm, solid, engrave=options.polarity == "engrave") if mesh_formats else None
    triangulation = None
    if triangulator is not None and options.adaptive_mesh:
        # Started before the images: pydelatin holds Python's lock, so only another process
        # can triangulate while they are written (docs/benchmarks.md, the mesh beside the images).
        triangulation = triangulator.submit(top, options.max_triangles, options.mesh_error_mm)

    started = time.perf_counter()
    if "exr" in options.formats:
        report.files["exr"] = _put(
            out_dir / f"{stem}.relief.exr", lambda p: write_height_exr(p, heights_mm, attributes=attributes)
        )
    if "png" in options.formats:
        report.files["png"] = _put(
            out_dir / f"{stem}.relief.png", lambda p: write_height_png16(p, heights_mm, top=options.relief_depth_mm)
        )
    if "preview" in options.formats:
        brightness = shade(heights_mm, pixel_size=pixel_mm, azimuth_deg=options.light_azimuth_deg,
                           elevation_deg=options.light_elevation_deg)
        report.files["preview"] = _put(out_dir / f"{stem}.preview.png", lambda p: write_grey_png(p, brightness))
    report.seconds["images"] = time.perf_counter() - started

    if mesh_formats:
        started = time.perf_counter()  # with a triangulator, the wait for it and the solid around its top
        mesh = solid_on_top(top, solid, max_triangles=options.max_triangles, method=options.mesh_method,
                            max_error_mm=options.mesh_error_mm, triangulation=triangulation)
        error = mesh.metadata["max_error_mm"]
        mesh = make_plaque(mesh, plaque_width, plaque_height, options.plaque())
        report.triangles = int(len(mesh.faces))
        report.mesh_method = options.mesh_method if options.max_triangles is not None else "full grid"
        report.mesh_max_error_mm = None if error is None else _micron(error)
        extent = mesh.bounds[1] - mesh.bounds[0]
        report.width_mm, report.height_mm, report.thickness_mm = (_micron(v) for v in extent)
        report.seconds["mesh"] = time.perf_counter() - started
        started = time.perf_counter()
        for fmt in mesh_formats:
            path = out_dir / f"{stem}.{fmt}"
            write_bytes_atomic(path, export_mesh(mesh, fmt))
            report.files[fmt] = str(path)
        report.seconds["mesh_export"] = time.perf_counter() - started
    return report


def _micron(value: float) -> float:
    return round(float(value), 3)


def _put(path: Path, writer) -> str:
    writer(path)
    return str(path)


# The drafted edges may lower a picture of small figures (relief_top_mm); past this share of
# the depth asked, the photo's report and the command line say so.
DRAFT_WARNING_SHARE = 0.9


def draft_warnings(report: ExportReport, options: ExportOptions) -> list[str]:
    """A warning when the drafted edges lowered the whole picture (every figure too narrow
    for the depth asked at the edge angle, :func:`relief.core.compose.draft_edges`): the
    user asked for ``--depth-mm`` and the file stands lower, which they should hear of
    before they print it rather than after."""
    asked, top = report.relief_depth_mm, report.relief_top_mm
    if options.edge_angle_deg <= 0 or asked <= 0 or top >= DRAFT_WARNING_SHARE * asked:
        return []
    return [f"the relief stands {top:.2f} mm high, not the {asked:g} mm asked: its figures are too narrow for "
            f"that depth with edges drafted at {options.edge_angle_deg:g} degrees; make the plaque larger "
            f"(--size-mm) or the edges steeper (--edge-angle)"]

"""Writing a finished relief in the formats users ask for: height maps, preview, meshes.

Shared by ``relief-from-depth`` and ``relief-predict`` so both give the same files.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from relief.atomic import write_bytes_atomic
from relief.core import scale_relief, shade
from relief.core.compose import draft_edges
from relief.io import write_grey_png, write_height_exr, write_height_png16
from relief.mesh import DEFAULT_MAX_ERROR_MM, MESH_FORMATS, export_mesh, relief_solid, solid_size
from relief.settings import SettingError, check, setting, settings

IMAGE_FORMATS = ("exr", "png", "preview")
# The smallest triangle budget a mesh can keep: a solid needs its sides and bottom too.
MIN_TRIANGLES = 1000
# The largest: about 2 GB of STL, far past what a slicer or a mill's software opens.
MAX_TRIANGLES = 50_000_000
# Physical sizes above this (mm) are taken for a typo.
MAX_SIZE_MM = 10_000.0
ALL_FORMATS = IMAGE_FORMATS + MESH_FORMATS
DEFAULT_FORMATS = ("exr", "png", "preview", "stl")


@dataclass(frozen=True)
class ExportOptions:
    """How a relief becomes files; each field describes itself (:mod:`relief.settings`).

    Attributes:
        formats: any of ``exr`` (float32 heights in mm), ``png`` (16-bit heights, 0 to the
            relief depth), ``preview`` (shaded 8-bit PNG), ``stl``, ``obj``, ``ply``, ``3mf``.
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

    def __post_init__(self):
        check(self)
        described = {s.name: s for s in settings(self)}
        if (self.long_side_mm is None) == (self.width_mm is None):
            raise SettingError(described["long_side_mm"], "or the width must be given: exactly one of them")
        if self.mesh_error_mm > self.relief_depth_mm:
            raise SettingError(described["mesh_error_mm"], "must be at most the relief depth "
                               f"({self.relief_depth_mm:g} mm)", self.mesh_error_mm)


@dataclass
class ExportReport:
    """What :func:`export_relief` wrote, with the physical figures.

    Sizes are millimetres rounded to 1 micron; with a mesh they are the mesh's own extent
    (``thickness_mm`` its height above the base plane).
    """

    files: dict[str, str] = field(default_factory=dict)
    width_mm: float = 0.0
    height_mm: float = 0.0
    relief_depth_mm: float = 0.0
    base_mm: float = 0.0
    thickness_mm: float = 0.0
    triangles: int | None = None
    mesh_method: str | None = None
    mesh_max_error_mm: float | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def export_relief(relief: np.ndarray, out_dir: str | Path, stem: str, options: ExportOptions) -> ExportReport:
    """Write ``relief`` (``(H, W)``, any unit, background at 0) in every requested format.

    The relief is scaled to ``options.relief_depth_mm`` first; height maps store
    millimetres above the relief's lowest level. Files are ``<stem>.relief.exr``,
    ``<stem>.relief.png``, ``<stem>.preview.png`` and ``<stem>.<mesh format>``, each written
    atomically.
    """
    out_dir = Path(out_dir)
    size = solid_size(relief.shape, long_side_mm=options.long_side_mm, width_mm=options.width_mm,
                      relief_depth_mm=options.relief_depth_mm, base_mm=options.base_mm)
    report = ExportReport(width_mm=_micron(size.width_mm), height_mm=_micron(size.height_mm),
                          relief_depth_mm=_micron(size.relief_depth_mm), base_mm=_micron(size.base_mm),
                          thickness_mm=_micron(size.relief_depth_mm + size.base_mm))
    scaled = scale_relief(relief, options.relief_depth_mm)
    pixel_mm = size.width_mm / (relief.shape[1] - 1)
    if options.edge_angle_deg > 0:
        scaled = draft_edges(scaled, relief > 0, pixel_mm=pixel_mm, angle_deg=options.edge_angle_deg)
    heights_mm = scaled - min(scaled.min(), 0.0)
    attributes = {"units": "mm", "pixel_size": float(pixel_mm)}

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

    mesh_formats = [fmt for fmt in options.formats if fmt in MESH_FORMATS]
    if mesh_formats:
        started = time.perf_counter()
        mesh = relief_solid(scaled, size, engrave=options.polarity == "engrave", max_triangles=options.max_triangles,
                            method=options.mesh_method, max_error_mm=options.mesh_error_mm)
        report.triangles = int(len(mesh.faces))
        report.mesh_method = options.mesh_method if options.max_triangles is not None else "full grid"
        error = mesh.metadata["max_error_mm"]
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

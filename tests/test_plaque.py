"""The plaque: shapes, frame, hangers and bend on the example portrait's relief, checked as
solids by trimesh and admesh and sliced by PrusaSlicer."""

import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from relief.export import ExportOptions, export_relief
from relief.plaque import KEYHOLE_HEAD_MM, PlaqueError

ROOT = Path(__file__).resolve().parents[1]
PORTRAIT = ROOT / "examples" / "photos" / "grace_hopper.jpg"

EVERY_OPTION = dict(shape="oval", frame_mm=6.0, hang="keyhole", base_mm=6.0, bend_mm=90.0)
OPTIONS = {
    "rounded": dict(shape="rounded", corner_mm=15.0),
    "oval": dict(shape="oval"),
    "circle": dict(shape="circle"),
    "frame": dict(frame_mm=8.0, frame_height_mm=4.0),
    "circle-frame": dict(shape="circle", frame_mm=5.0),
    "keyhole": dict(hang="keyhole", base_mm=6.0),
    "holes": dict(shape="rounded", hang="holes"),
    "convex": dict(bend_mm=60.0),
    "concave": dict(bend_mm=-70.0),
    "engrave-frame": dict(polarity="engrave", frame_mm=5.0, shape="rounded"),
    "everything": EVERY_OPTION,
}
SMALL = dict(long_side_mm=100.0, max_triangles=300_000)


@pytest.fixture(scope="module")
def portrait_relief(tmp_path_factory):
    """The example portrait's relief from the shipped model, (H, W)."""
    from relief.pipeline import PhotoRunner
    from relief.predict import PredictConfig

    runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=("exr",))))
    _, relief = runner.relief(PORTRAIT, tmp_path_factory.mktemp("portrait"))
    return relief


def _plaque(relief, folder: Path, **changes) -> tuple[trimesh.Trimesh, dict]:
    options = ExportOptions(formats=("stl",), **{**SMALL, **changes})
    report = export_relief(relief, folder, "plaque", options)
    mesh = trimesh.load(report.files["stl"], force="mesh")
    return mesh, report.as_dict()


@pytest.mark.parametrize("name", sorted(OPTIONS))
def test_every_plaque_option_gives_one_closed_body(portrait_relief, tmp_path, name):
    mesh, report = _plaque(portrait_relief, tmp_path, **OPTIONS[name])
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert len(mesh.split(only_watertight=False)) == 1
    assert mesh.bounds[0][2] == pytest.approx(0.0, abs=1e-6)
    if shutil.which("admesh"):
        checked = subprocess.run(["admesh", report["files"]["stl"]], capture_output=True, text=True, check=True).stdout
        figures = dict(re.findall(r"([A-Z][a-z ]+?)\s*:\s*(\d+)\b", checked))
        assert figures["Number of parts"] == "1"
        # Normals too: a boolean's sliver (the frame's circle across the picture's triangles)
        # once had a normal that float32 coordinates no longer fixed (relief.plaque.SLIVER_MM).
        for repair in ("Degenerate facets", "Edges fixed", "Facets removed", "Facets added", "Facets reversed",
                       "Backwards edges", "Normals fixed"):
            assert figures[repair] == "0", (repair, checked)


def test_shapes_keep_the_plaque_size(portrait_relief, tmp_path):
    rectangle, _ = _plaque(portrait_relief, tmp_path / "r")
    width, height = rectangle.extents[:2]
    for shape in ("rounded", "oval"):
        mesh, _ = _plaque(portrait_relief, tmp_path / shape, shape=shape)
        assert mesh.extents[:2] == pytest.approx((width, height), abs=0.02)
        assert mesh.volume < rectangle.volume
    circle, _ = _plaque(portrait_relief, tmp_path / "c", shape="circle")
    short = min(width, height)
    assert circle.extents[:2] == pytest.approx((short, short), abs=0.02)
    # An oval's area is pi/4 of its rectangle: the base's footprint says so.
    oval, _ = _plaque(portrait_relief, tmp_path / "o", shape="oval")
    base = _area(oval, 0.5)
    assert base == pytest.approx(np.pi / 4 * width * height, rel=0.002)


def test_the_frame_rises_to_its_height_around_the_whole_picture(portrait_relief, tmp_path):
    mesh, report = _plaque(portrait_relief, tmp_path, frame_mm=8.0, frame_height_mm=4.0)
    base, depth = 3.0, 5.0
    assert report["width_mm"] == pytest.approx(100.0, abs=1e-3) or report["height_mm"] == pytest.approx(100.0, abs=1e-3)
    # Probe straight down in the middle of each frame bar: the top is at base + frame height.
    (x0, y0, _), (x1, y1, _) = mesh.bounds
    probes = [((x0 + x1) / 2, y0 + 4), ((x0 + x1) / 2, y1 - 4), (x0 + 4, (y0 + y1) / 2), (x1 - 4, (y0 + y1) / 2)]
    tops = _heights(mesh, probes)
    assert tops == pytest.approx([base + 4.0] * 4, abs=1e-6)
    # Inside the frame the relief keeps its own depth, above the frame where it is highest.
    assert mesh.bounds[1][2] == pytest.approx(base + depth, abs=1e-3)


def test_a_bent_plaque_has_the_radius_asked_for(portrait_relief, tmp_path):
    for radius in (60.0, -70.0):
        mesh, _ = _plaque(portrait_relief, tmp_path / str(radius), bend_mm=radius)
        assert mesh.is_watertight
        # The back lies on the cylinder: the innermost surface about the axis for a convex
        # bend, the outermost for a concave one (the base is 3 mm thick, so 1 mm tells them
        # apart). A first fit on the faces looking down finds the axis well enough to choose.
        down = mesh.vertices[np.unique(mesh.faces[mesh.face_normals[:, 2] < -0.3])]
        centre, _ = _circle(down[:, 0], down[:, 2])
        for band in (1.0, 0.1, 0.01):  # each fit's axis chooses the back more closely for the next
            distance = np.hypot(mesh.vertices[:, 0] - centre[0], mesh.vertices[:, 2] - centre[1])
            back = distance < distance.min() + band if radius > 0 else distance > distance.max() - band
            points = mesh.vertices[back]
            centre, fitted = _circle(points[:, 0], points[:, 2])
        assert len(points) > 100
        assert fitted == pytest.approx(abs(radius), abs=0.05)
        # Convex: the axis behind the plaque; concave: in front of it.
        assert (centre[1] < points[:, 2].min()) == (radius > 0)


def test_hangers_are_pockets_in_the_back(portrait_relief, tmp_path):
    flat, _ = _plaque(portrait_relief, tmp_path / "flat", base_mm=6.0)
    keyhole, _ = _plaque(portrait_relief, tmp_path / "keyhole", base_mm=6.0, hang="keyhole")
    holes, _ = _plaque(portrait_relief, tmp_path / "holes", base_mm=6.0, hang="holes")
    for mesh in (keyhole, holes):
        assert mesh.volume < flat.volume
        assert mesh.extents == pytest.approx(flat.extents, abs=1e-6)
    # The keyhole's back opening is narrower behind the round entry (the lip holds the head):
    # a section just inside the back shows the entry and the slot, a deeper one the head's channel.
    shallow = _area(keyhole, 0.5)
    deep = _area(keyhole, 3.0)
    outline = _area(flat, 0.5)
    pocket_shallow, pocket_deep = outline - shallow, outline - deep
    assert pocket_deep > pocket_shallow > np.pi * (KEYHOLE_HEAD_MM / 2) ** 2
    # Nothing is cut above the pocket's roof: the picture side is untouched.
    assert _area(keyhole, 5.7) == \
        pytest.approx(outline, rel=1e-6)


def test_a_keyhole_on_a_thin_base_is_refused_in_one_line(tmp_path):
    from relief.cli.from_depth import main

    result = CliRunner().invoke(main, [str(ROOT / "examples" / "bust.exr"), "--out", str(tmp_path),
                                       "--hang", "keyhole", "--base-mm", "1"])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1
    assert "--hang keyhole needs a base of at least 5.5 mm, got 1 mm" in lines[0]
    assert not list(tmp_path.iterdir())  # refused before any work


@pytest.mark.parametrize("changes, words", [
    (dict(frame_mm=80.0, long_side_mm=150.0), "--frame-mm leaves no picture"),
    (dict(bend_mm=2.0), "--bend-mm must be 0 (flat) or at least 5 mm"),
    (dict(bend_mm=-6.0), "--bend-mm is a concave bend tighter than the plaque is thick"),
    (dict(hang="holes", base_mm=2.0), "--hang holes needs a base of at least 3 mm"),
])
def test_impossible_plaques_are_refused_before_work(tmp_path, changes, words):
    from relief.cli.from_depth import main

    args = [str(ROOT / "examples" / "bust.exr"), "--out", str(tmp_path)]
    for key, value in changes.items():
        args += ["--" + key.replace("_", "-").replace("long-side-mm", "size-mm"), str(value)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2, result.output
    assert words in result.output


def test_a_bend_that_wraps_past_a_turn_is_refused_per_photo(portrait_relief, tmp_path):
    with pytest.raises(PlaqueError, match="wraps past a full turn.*at least 17 mm"):
        _plaque(portrait_relief, tmp_path, width_mm=100.0, long_side_mm=None, bend_mm=16.0)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("prusa-slicer") is None, reason="PrusaSlicer is not installed (apt-get install "
                                                                 "prusa-slicer); make test installs it as root")
def test_prusaslicer_slices_the_default_and_the_full_plaque(portrait_relief, tmp_path):
    for name, changes in (("default", {}), ("everything", EVERY_OPTION)):
        folder = tmp_path / name
        options = replace(ExportOptions(formats=("stl", "3mf")), **changes)
        report = export_relief(portrait_relief, folder, "plaque", options)
        gcode = folder / "plaque.gcode"
        done = subprocess.run(["prusa-slicer", "--export-gcode", "--output", str(gcode), report.files["stl"]],
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        layers = gcode.read_text().count(";LAYER_CHANGE")
        # Every layer of the solid's height is printed (PrusaSlicer's default layers are 0.3 mm).
        assert layers >= report.thickness_mm / 0.3 - 1


def _heights(mesh: trimesh.Trimesh, points) -> list[float]:
    """The solid's top at each ``(x, y)``: the highest point of a 0.2 mm square column cut from it."""
    import manifold3d

    solid = _manifold(mesh)
    tops = []
    for x, y in points:
        column = manifold3d.Manifold.cube((0.2, 0.2, 1000.0)).translate((x - 0.1, y - 0.1, -1.0))
        tops.append(float((solid ^ column).bounding_box()[5]))
    return tops


def _manifold(mesh: trimesh.Trimesh):
    import manifold3d

    return manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.asarray(mesh.vertices, dtype=np.float64),
                                                 tri_verts=np.asarray(mesh.faces, dtype=np.uint64)))


def _area(mesh: trimesh.Trimesh, z: float) -> float:
    """The area of the solid's horizontal section at height ``z`` (mm^2), by manifold3d."""
    return float(_manifold(mesh).slice(z).area())


def _circle(x: np.ndarray, y: np.ndarray) -> tuple[tuple[float, float], float]:
    """The least-squares circle through ``(x, y)`` (Kasa's fit): centre and radius."""
    a = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    (cx, cy, c), *_ = np.linalg.lstsq(a, x ** 2 + y ** 2, rcond=None)
    return (cx, cy), float(np.sqrt(c + cx ** 2 + cy ** 2))


def test_a_person_cut_by_a_curved_outline_sinks_into_the_base_along_it(portrait_relief, tmp_path):
    from scipy.ndimage import binary_erosion

    from relief.io import read_exr
    from relief.plaque import picture_inside

    for shape, frame in (("oval", 0.0), ("circle", 5.0)):
        options = ExportOptions(formats=("exr", "stl"), shape=shape, frame_mm=frame, **SMALL)
        report = export_relief(portrait_relief, tmp_path / shape, "plaque", options)
        heights = read_exr(report.files["exr"])[0]["Y"]
        inside = picture_inside(options.plaque(), report.width_mm, report.height_mm, heights.shape)
        outline = inside & ~binary_erosion(inside)
        # The portrait's shoulders reach the outline: there they are at the base, not a wall.
        assert (portrait_relief[outline] > 0).mean() > 0.1
        assert heights[outline].max() < 0.05 and (heights[~inside] == 0).all()
        assert heights[inside].max() > 4.0  # the rest keeps its depth

"""Relief solids are watertight, sized in millimetres, within budget, and export in every format."""

import io
import json

import numpy as np
import pytest
import trimesh

from relief.mesh import MESH_FORMATS, export_mesh, relief_solid, solid_size


def _bumps(rows=60, cols=90):
    yy, xx = np.mgrid[0:rows, 0:cols]
    return np.exp(-((xx - 30) ** 2 + (yy - 20) ** 2) / 60.0) + 0.5 * np.exp(-((xx - 70) ** 2 + (yy - 40) ** 2) / 150.0)


@pytest.mark.parametrize("engrave", [False, True])
@pytest.mark.parametrize("budget", [None, 2000])
def test_solid_is_watertight_with_the_requested_size(engrave, budget):
    relief = _bumps()
    size = solid_size(relief.shape, long_side_mm=120.0, relief_depth_mm=4.0, base_mm=2.5)
    mesh = relief_solid(relief, size, engrave=engrave, max_triangles=budget)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    (x0, y0, z0), (x1, y1, z1) = mesh.bounds
    assert (x1 - x0, y1 - y0) == pytest.approx((120.0, 120.0 * 59 / 89), abs=1e-9)
    assert z0 == 0.0
    assert z1 == pytest.approx(6.5, abs=0.02 if budget else 1e-9)
    if budget:
        assert len(mesh.faces) <= budget


def test_width_sets_the_size_and_budget_follows_the_surface():
    relief = _bumps()
    size = solid_size(relief.shape, width_mm=45.0, relief_depth_mm=3.0, base_mm=1.0)
    assert size.width_mm == pytest.approx(45.0)
    mesh = relief_solid(relief, size, max_triangles=1500)
    # The adaptive top puts the peak (row 20, column 30) where the image has it.
    top = mesh.vertices[np.argmax(mesh.vertices[:, 2])]
    step = 45.0 / 89
    assert top[0] == pytest.approx(30 * step, abs=2 * step)
    assert top[1] == pytest.approx((59 - 20) * step, abs=2 * step)


def test_emboss_and_engrave_are_mirror_images_in_height():
    relief = _bumps(20, 30)
    size = solid_size(relief.shape, long_side_mm=30.0, relief_depth_mm=2.0, base_mm=1.0)
    up = relief_solid(relief, size)
    down = relief_solid(relief, size, engrave=True)
    n = relief.size
    np.testing.assert_allclose(up.vertices[:n, 2] - 1.0, 3.0 - down.vertices[:n, 2], atol=1e-12)


@pytest.mark.parametrize("file_type", MESH_FORMATS)
def test_every_format_round_trips_through_trimesh(file_type):
    relief = _bumps(30, 40)
    size = solid_size(relief.shape, long_side_mm=80.0, relief_depth_mm=3.0, base_mm=2.0)
    mesh = relief_solid(relief, size, max_triangles=800)
    loaded = trimesh.load(io.BytesIO(export_mesh(mesh, file_type)), file_type=file_type, force="mesh")
    if file_type == "glb":
        loaded.apply_scale(1000.0)  # glTF is in metres
    loaded.merge_vertices()
    assert loaded.is_watertight
    assert loaded.bounds == pytest.approx(mesh.bounds, abs=1e-4)
    assert abs(loaded.volume - mesh.volume) < 1e-3 * mesh.volume


@pytest.mark.parametrize("file_type", ["glb", "obj"])
def test_glb_and_obj_hold_the_stl_vertices_to_a_micron(file_type):
    relief = _bumps(30, 40)
    size = solid_size(relief.shape, long_side_mm=80.0, relief_depth_mm=3.0, base_mm=2.0)
    mesh = relief_solid(relief, size, max_triangles=800)
    stl = trimesh.load(io.BytesIO(export_mesh(mesh, "stl")), file_type="stl", force="mesh")
    other = trimesh.load(io.BytesIO(export_mesh(mesh, file_type)), file_type=file_type, force="mesh")
    scale = 1000.0 if file_type == "glb" else 1.0  # the GLB's metres
    ours = np.unique(np.round(np.asarray(other.vertices) * scale, 3), axis=0)
    theirs = np.unique(np.round(np.asarray(stl.vertices), 3), axis=0)
    assert ours.shape == theirs.shape == (len(mesh.vertices), 3)
    assert np.abs(ours - theirs).max() < 1e-3
    assert np.abs(other.extents * scale - stl.extents).max() < 1e-3
    if file_type == "glb":
        # The normals travel in the file (three.js shades with them): the JSON chunk's
        # primitive names a NORMAL accessor of one unit vector per vertex.
        data = export_mesh(mesh, "glb")
        length = int.from_bytes(data[12:16], "little")
        gltf = json.loads(data[20:20 + length])
        primitive = gltf["meshes"][0]["primitives"][0]
        normals = gltf["accessors"][primitive["attributes"]["NORMAL"]]
        positions = gltf["accessors"][primitive["attributes"]["POSITION"]]
        # One normal per vertex; vertices on sharp edges are split (one per side).
        assert normals["count"] == positions["count"] >= len(mesh.vertices) and normals["type"] == "VEC3"
        assert gltf["asset"]["version"] == "2.0"


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="exactly one"):
        solid_size((10, 10), long_side_mm=10, width_mm=10, relief_depth_mm=1, base_mm=1)
    with pytest.raises(ValueError, match="relief depth"):
        solid_size((10, 10), long_side_mm=10, relief_depth_mm=0, base_mm=1)
    with pytest.raises(ValueError, match="budget"):
        relief_solid(
            np.ones((10, 10)), solid_size((10, 10), long_side_mm=10, relief_depth_mm=1, base_mm=1), max_triangles=4
        )


def test_grid_method_meets_the_budget_and_keeps_the_size():
    relief = _bumps(300, 400)
    size = solid_size(relief.shape, long_side_mm=100.0, relief_depth_mm=3.0, base_mm=2.0)
    mesh = relief_solid(relief, size, max_triangles=20000, method="grid")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert 15000 < len(mesh.faces) <= 20000
    assert mesh.bounds[1][0] == pytest.approx(100.0) and mesh.bounds[1][1] == pytest.approx(100.0 * 299 / 399, rel=0.01)
    # A budget the full grid meets keeps one vertex per pixel.
    assert len(relief_solid(relief[:20, :30], size, max_triangles=10**6, method="grid").vertices) > 20 * 30


@pytest.mark.parametrize("method", ["grid", "adaptive"])
def test_a_coarsened_mesh_keeps_the_stated_size_to_the_micron(method):
    """A 1280x886 relief meshed within 100 k triangles spans exactly the size it reports
    (a coarser grid used to round rows and columns apart: 0.044 mm too tall)."""
    v, u = np.mgrid[0:886, 0:1280]
    relief = np.sin(u / 40.0) * np.cos(v / 30.0)
    size = solid_size(relief.shape, long_side_mm=150.0, relief_depth_mm=4.0, base_mm=2.0)
    mesh = relief_solid(relief, size, max_triangles=100_000, method=method)
    extent = mesh.bounds[1] - mesh.bounds[0]
    assert len(mesh.faces) <= 100_000 and mesh.is_watertight
    assert np.abs(extent[:2] - [size.width_mm, size.height_mm]).max() < 1e-6, extent
    # The thickness is the mesh's own (reported as such): a coarser surface may miss the peak.
    assert 6.0 - 0.01 <= extent[2] <= 6.0 + 1e-9

"""relief-from-depth end to end: compression of steps, flat background, meshes, bad inputs."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from PIL import Image

from relief.cli.from_depth import main
from relief.exr import read_exr, write_exr

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "bust.exr"


def _box_on_plane(tmp_path, name="box.exr"):
    depth = np.full((96, 128), 2.0, np.float32)  # a wall 2 m away
    depth[30:70, 40:90] = 1.4  # a box 0.6 m in front of it
    path = tmp_path / name
    write_exr(path, {"Z": depth}, attributes={"pixel_size": 0.005})
    return path, depth


def _run(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_step_is_compressed_background_flat_and_stl_watertight(tmp_path):
    path, depth = _box_on_plane(tmp_path)
    out = tmp_path / "out"
    result = _run(
        path, "--out", out, "--formats", "exr,png,preview,stl", "--size-mm", 100, "--depth-mm", 4, "--base-mm", 2
    )
    assert result.exit_code == 0, result.output
    relief = read_exr(out / "box.relief.exr")[0]["Y"].astype(np.float64)
    box = depth < 2.0
    interior = relief[35:65, 45:85]
    background = relief[~box]
    # The scene's step (120 pixel units against 50-pixel-wide faces) is squashed: the box
    # top is flat, and it rises above the wall by little compared with its own size.
    step = interior.mean() - background.mean()
    assert step > 0
    assert step / relief.max() > 0.5  # the step is the relief, not noise
    assert background.std() < 0.05 * step and interior.std() < 0.05 * step
    scene_ratio = (2.0 - 1.4) / 0.005 / 50  # step height over box width, in pixels
    box_width_mm = 50 * 100.0 / 127  # 50 pixels at 100 mm over 127 pixel steps
    relief_ratio = step / box_width_mm  # the same ratio in the relief, mm over mm
    assert relief_ratio < 0.1 * scene_ratio
    mesh = trimesh.load(out / "box.stl")
    assert mesh.is_watertight
    extent = mesh.bounds[1] - mesh.bounds[0]
    np.testing.assert_allclose(extent, [100.0, 100.0 * 95 / 127, 6.0], atol=1e-3)
    report = json.loads((out / "box.json").read_text())
    assert report["pixel_size"] == pytest.approx(0.005)
    assert json.loads((out / "relief-from-depth.json").read_text())["config"]["export"]["relief_depth_mm"] == 4.0
    preview = np.asarray(Image.open(out / "box.preview.png"))
    assert preview.shape == depth.shape and preview.std() > 0
    assert not list(out.glob(".*partial*"))


def test_mask_keeps_background_exactly_zero(tmp_path):
    path, depth = _box_on_plane(tmp_path)
    Image.fromarray(((depth < 2.0) * 255).astype(np.uint8)).save(tmp_path / "box.mask.png")
    out = tmp_path / "out"
    result = _run(path, "--out", out, "--formats", "exr,obj", "--polarity", "engrave", "--max-triangles", 3000,
                  "--edge-angle", 0)
    assert result.exit_code == 0, result.output
    relief = read_exr(out / "box.relief.exr")[0]["Y"]
    assert (relief[depth == 2.0] == 0).all() and relief.max() == pytest.approx(5.0)
    mesh = trimesh.load(out / "box.obj", force="mesh")
    mesh.merge_vertices()
    assert mesh.is_watertight and len(mesh.faces) <= 3000


def test_one_bad_input_does_not_stop_the_others(tmp_path):
    good, _ = _box_on_plane(tmp_path, "good.exr")
    (tmp_path / "corrupt.exr").write_bytes(b"garbage")
    np.save(tmp_path / "nan.npy", np.full((8, 8), np.nan))
    np.save(tmp_path / "small.npy", np.ones((12, 12)))
    np.save(tmp_path / "shape.npy", np.ones((4, 4, 4)))
    Image.fromarray(np.zeros((12, 12), np.uint8)).save(tmp_path / "small.mask.png")
    np.save(tmp_path / "sized.npy", np.random.default_rng(0).random((10, 10)))
    Image.fromarray(np.full((9, 10), 255, np.uint8)).save(tmp_path / "sized.mask.png")
    inputs = ["corrupt.exr", "good.exr", "nan.npy", "small.npy", "shape.npy", "sized.npy", "missing.exr"]
    out = tmp_path / "out"
    result = CliRunner().invoke(main, [str(tmp_path / n) for n in inputs] + ["--out", str(out), "--formats", "exr,stl"])
    assert result.exit_code == 1
    errors = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 6
    for name, needle in [
        ("corrupt.exr", "cannot be read"),
        ("nan.npy", "no finite value"),
        ("small.mask.png", "empty"),
        ("shape.npy", "2-D"),
        ("sized.mask.png", "resize the mask"),
        ("missing.exr", "cannot be read"),
    ]:
        assert any(name in line and needle in line for line in errors), (name, errors)
    assert (out / "good.stl").exists() and (out / "good.relief.exr").exists()
    assert "1 of 7 map(s) done, 6 failed" in result.output


def test_pixel_size_is_estimated_with_a_warning(tmp_path):
    yy, xx = np.mgrid[0:40, 0:50]
    height = (np.exp(-((xx - 25) ** 2 + (yy - 20) ** 2) / 80.0) * 60000).astype(np.uint16)
    Image.fromarray(height).save(tmp_path / "dome.png")
    result = _run(tmp_path / "dome.png", "--out", tmp_path / "out", "--kind", "height", "--formats", "png")
    assert result.exit_code == 0
    assert "no pixel size known" in result.output
    relief = np.asarray(Image.open(tmp_path / "out" / "dome.relief.png"))
    assert relief.dtype == np.uint16 and relief.max() == 65535
    assert np.unravel_index(np.argmax(relief), relief.shape) == pytest.approx((20, 25), abs=1)


def test_a_map_the_drafted_edges_lower_is_reported_with_the_fix(tmp_path):
    depth = np.full((96, 240), 2.0, np.float32)  # a wall 2 m away
    for left in (40, 110, 180):
        depth[20:80, left:left + 8] = 1.4  # posts 5 mm wide on the 150 mm plaque, 0.6 m in front of it
    write_exr(tmp_path / "posts.exr", {"Z": depth}, attributes={"pixel_size": 0.005})
    Image.fromarray(((depth < 2.0) * 255).astype(np.uint8)).save(tmp_path / "posts.mask.png")
    result = _run(tmp_path / "posts.exr", "--mask", tmp_path / "posts.mask.png", "--out", tmp_path / "out",
                  "--formats", "exr")
    assert result.exit_code == 0, result.output
    assert "warning: " in result.output and "not the 5 mm asked" in result.output and "--size-mm" in result.output
    report = json.loads((tmp_path / "out" / "posts.json").read_text())
    assert report["relief_top_mm"] < 4.5 and "not the 5 mm asked" in report["warning"]


def test_usage_errors(tmp_path):
    path, _ = _box_on_plane(tmp_path)
    result = CliRunner().invoke(main, [str(path), "--out", str(tmp_path / "o"), "--formats", "stl,gif"])
    assert result.exit_code == 2 and "gif" in result.output
    result = CliRunner().invoke(main, [str(path), str(path), "--out", str(tmp_path / "o"), "--mask", str(path)])
    assert result.exit_code == 2


def test_the_bundled_example_runs(tmp_path):
    result = _run(EXAMPLE, "--out", tmp_path, "--formats", "exr,preview,3mf", "--max-triangles", 20000)
    assert result.exit_code == 0, result.output
    mesh = trimesh.load(tmp_path / "bust.3mf", force="mesh")
    assert mesh.is_watertight and len(mesh.faces) <= 20000

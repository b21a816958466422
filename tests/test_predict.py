"""relief-predict and relief-eval with a small model trained in the test itself."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner
from PIL import Image

from relief.cli.evaluate import main as evaluate
from relief.cli.predict import main as predict
from relief.exr import read_exr

from synthetic_shards import make_training_shards

pytestmark = pytest.mark.slow
HOPPER = Path(__file__).resolve().parents[1] / "examples" / "photos" / "grace_hopper.jpg"


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    from train.config import Stage, TrainConfig
    from train.trainer import train

    root = tmp_path_factory.mktemp("model")
    data = make_training_shards(root / "data", scenes=3, views=6, size=48)
    config = TrainConfig(
        data=str(data),
        stages=(Stage("snet-l2", "tiny", "l2", 2, style="l2"), Stage("dnet", "tiny", "detail", 1)),
        batch_size=4,
        crop=48,
        workers=0,
        val_every=3,
        log_every=1000,
    )
    train(config, root / "run", progress=False)
    return root / "run" / "models" / "snet-l2.safetensors"


def _person_photo(size=(96, 128), seed=0):
    """A 'person' (an ellipse) on a background, and its mask."""
    rng = np.random.default_rng(seed)
    width, height = size
    v, u = np.mgrid[0:height, 0:width]
    mask = ((u - width / 2) / (width * 0.2)) ** 2 + ((v - height / 2) / (height * 0.35)) ** 2 < 1
    rgb = np.where(mask[..., None], [200, 150, 120], [60, 90, 140]) + rng.integers(0, 20, (height, width, 3))
    return rgb.astype(np.uint8), mask


def _save_mask(mask, path):
    Image.fromarray((mask * 255).astype(np.uint8)).save(path)


def _folder_with_a_person(folder: Path, name: str) -> Path:
    """``folder``, made, holding the photo ``name`` of :func:`_person_photo` and its mask beside it."""
    folder.mkdir()
    rgb, mask = _person_photo()
    Image.fromarray(rgb).save(folder / name)
    _save_mask(mask, folder / f"{Path(name).stem}.mask.png")
    return folder


def _run(model, *args):
    return CliRunner().invoke(predict, [*map(str, args), "--model", str(model)], catch_exceptions=False)


def test_every_input_kind_is_read(model, tmp_path):
    photos = tmp_path / "photos"
    photos.mkdir()
    rgb, mask = _person_photo()
    kinds = {
        "rgb.jpg": Image.fromarray(rgb), "grey.png": Image.fromarray(rgb).convert("L"),
        "cmyk.jpg": Image.fromarray(rgb).convert("CMYK"), "tiff.tif": Image.fromarray(rgb),
        "webp.webp": Image.fromarray(rgb),
        "grey16.png": Image.fromarray((np.asarray(Image.fromarray(rgb).convert("L"), np.uint16) * 257)),
    }
    for name, image in kinds.items():
        image.save(photos / name, **({"quality": 95} if name.endswith(".jpg") else {}))
        _save_mask(mask, photos / f"{Path(name).stem}.mask.png")
    rgba = np.dstack([rgb, (mask * 255).astype(np.uint8)])
    Image.fromarray(rgba, "RGBA").save(photos / "alpha.png")  # mask from the alpha channel
    rotated = Image.fromarray(rgb)
    exif = rotated.getexif()
    exif[0x0112] = 6  # EXIF orientation: rotate 90 degrees clockwise to display
    rotated.save(photos / "rotated.jpg", exif=exif)
    _save_mask(np.rot90(mask, -1), photos / "rotated.mask.png")
    out = tmp_path / "out"
    result = _run(model, photos, "--out", out, "--formats", "exr,png,stl", "--size-mm", 80)
    assert result.exit_code == 0, result.output
    assert "8 of 8 photo(s) done, 0 failed" in result.output
    for name in list(kinds) + ["alpha.png", "rotated.jpg"]:
        stem = Path(name).stem
        report = json.loads((out / f"{stem}.json").read_text())
        expected = (rgb.shape[0], rgb.shape[1]) if stem == "rotated" else (rgb.shape[1], rgb.shape[0])
        assert tuple(report["size"]) == expected, name
        assert report["mask_source"] == ("alpha" if stem == "alpha" else f"sidecar:{photos / (stem + '.mask.png')}")
        relief = read_exr(out / f"{stem}.relief.exr")[0]["Y"]
        assert relief.shape == (expected[1], expected[0])
        saved_mask = np.asarray(Image.open(out / f"{stem}.mask.png")) > 127
        assert (relief[~saved_mask] == 0).all()
    mesh = trimesh.load(out / "rgb.stl")
    assert mesh.is_watertight
    assert max(mesh.extents[:2]) == pytest.approx(80.0, abs=1e-6)
    assert (out / "contact-sheet.png").exists()


def test_bad_photos_are_refused_and_the_rest_finish(model, tmp_path):
    photos = _folder_with_a_person(tmp_path / "photos", "good.jpg")
    rgb, mask = _person_photo()  # the same person, for the photos below
    (photos / "garbage.jpg").write_bytes(b"this is not a jpeg")
    data = (photos / "good.jpg").read_bytes()
    (photos / "truncated.jpg").write_bytes(data[: len(data) // 3])
    Image.fromarray(rgb[:16, :16]).save(photos / "tiny.png")
    Image.new("L", (10000, 9000)).save(photos / "huge.png")
    (photos / "notes.png").write_text("hello")
    Image.fromarray(rgb).save(photos / "sized.png")
    _save_mask(mask[:50], photos / "sized.mask.png")
    Image.fromarray(np.full((96, 128, 3), 128, np.uint8)).save(photos / "empty.png")  # nobody to find
    result = _run(model, photos, "--out", tmp_path / "out", "--formats", "exr")
    assert result.exit_code == 1
    errors = {
        line.split(":")[1].strip().split("/")[-1]: line
        for line in result.output.splitlines()
        if line.startswith("error:")
    }
    expected = {"garbage.jpg": "cannot be read", "truncated.jpg": "cannot be read", "tiny.png": "too small",
                "huge.png": "megapixels", "notes.png": "cannot be read", "sized.mask.png": "resize the mask",
                "empty.png": "no person found"}
    for name, needle in expected.items():
        assert any(name in line and needle in line for line in errors.values()), (name, errors)
    assert "1 of 8 photo(s) done, 7 failed" in result.output
    assert (tmp_path / "out" / "good.relief.exr").exists()
    assert not list((tmp_path / "out").glob(".*partial*"))


def test_automatic_mask_on_a_real_photo(model, tmp_path):
    result = _run(model, HOPPER, "--out", tmp_path, "--formats", "png")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "grace_hopper.json").read_text())
    assert report["mask_source"] == "automatic (1 person)"
    mask = np.asarray(Image.open(tmp_path / "grace_hopper.mask.png")) > 127
    assert 0.3 < mask.mean() < 0.8 and mask[-1, mask.shape[1] // 2] and not mask[5, -5]  # body yes, sky no


def test_a_2048_photo_takes_the_two_scale_path(model, tmp_path):
    rgb, mask = _person_photo((2048, 1536))
    Image.fromarray(rgb).save(tmp_path / "big.png")
    _save_mask(mask, tmp_path / "big.mask.png")
    result = _run(model, tmp_path / "big.png", "--out", tmp_path / "out", "--formats", "exr")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "out" / "big.json").read_text())
    assert report["used_detail"] and max(report["structure_size"]) < 2048
    assert read_exr(tmp_path / "out" / "big.relief.exr")[0]["Y"].shape == (1536, 2048)


def test_a_photo_over_the_detail_size_is_composed_at_it(tmp_path, monkeypatch):
    """The example portrait at 2000x2344 px (4.7 MP, over DNet's 4 MP) with the shipped
    model and every default: its relief is composed at DNet's working size and enlarged after
    (:func:`relief.core.enlarge_relief`), not enlarged and then composed; the two agree to a
    hundredth of the depth, and the outline is not sunk by the enlarging (a groove of the
    background's 0 pulled in)."""
    import cv2

    import relief.pipeline as pipeline
    from relief.core import scale_relief
    from relief.export import ExportOptions
    from relief.predict import MAX_DETAIL_PIXELS, PredictConfig

    path = tmp_path / "big.png"
    Image.open(HOPPER).convert("RGB").resize((2000, 2344), Image.Resampling.LANCZOS).save(path)
    assert 2000 * 2344 > MAX_DETAIL_PIXELS
    runner = pipeline.PhotoRunner(PredictConfig(export=ExportOptions(formats=("png",))))
    sizes = []
    predict_relief = pipeline.predict_relief

    def recorded(*args, **kwargs):
        prediction = predict_relief(*args, **kwargs)
        sizes.append(prediction.height.shape)
        return prediction

    monkeypatch.setattr(pipeline, "predict_relief", recorded)
    _, composed_small = runner.relief(path, tmp_path)
    monkeypatch.setattr(pipeline, "predict_relief", lambda *a, **k: predict_relief(*a, **{**k, "full_size": True}))
    _, composed_full = runner.relief(path, tmp_path)
    assert sizes[0][1] < 2000 and composed_small.shape == composed_full.shape == (2344, 2000)
    small, full = scale_relief(composed_small, 5.0), scale_relief(composed_full, 5.0)
    persons = (small > 0) | (full > 0)
    assert np.sqrt(np.mean((small - full)[persons] ** 2)) < 0.01 * 5.0
    inside = cv2.distanceTransform(persons.astype(np.uint8), cv2.DIST_L2, 5)
    rim = persons & (inside <= 1.5)  # the outline's first pixels: 0.94 without the spreading, 1.06 with it
    assert small[rim].mean() >= 0.98 * full[rim].mean()


def test_eval_ranks_the_oracle_first(model, tmp_path):
    data = make_training_shards(tmp_path / "heldout", scenes=2, views=4, size=48, seed=99)
    result = CliRunner().invoke(evaluate, [str(data), "--model", str(model), "--out", str(tmp_path / "eval")],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "eval" / "eval.json").read_text())["summary"]
    ranking = sorted(summary, key=lambda m: summary[m]["angular_error_deg"])
    assert ranking[0] == "oracle" and summary["oracle"]["angular_error_deg"] < 1e-6
    assert set(summary) == {"model", "luminance (best)", "luminance (global)", "dome (best)", "dome (global)", "oracle"}
    assert summary["luminance (best)"]["background_gradient"] > summary["model"]["background_gradient"] == 0.0
    assert summary["oracle"]["shaded_ssim"] == pytest.approx(1.0) and summary["oracle"][
        "bandpass_corr"
    ] == pytest.approx(1.0)
    report = json.loads((tmp_path / "eval" / "eval.json").read_text())
    assert report["global_scales"].startswith("per scene")
    # One row per view, broken down by the persons each view shows (the synthetic shards
    # record no framing); each part scores every method.
    from relief.shards import iter_samples, list_shards

    shown = sorted({str(len(np.unique(s.mask)) - 1) for shard in list_shards(data) for s in iter_samples(shard)})
    assert sorted(report["by_persons"]) == shown and set(report["by_framing"]) == {"unknown"}
    assert sum(report["photos_by"]["persons"].values()) == report["photos"] == 8
    assert all(set(part) == set(summary) for part in report["by_persons"].values())
    assert (tmp_path / "eval" / "eval.md").read_text().count("|") > 20 and (tmp_path / "eval" / "cases.png").exists()


@pytest.mark.parametrize("style", ["l2", "l1", "normal"])
def test_the_shipped_default_model_loads_and_predicts(style):
    import torch

    from relief.model import load_model, style_path

    network, info = load_model(style_path(style))
    assert info["style"] == style and info["training_data"]["shards"] >= 2
    out = network(torch.rand(1, network.in_channels, 65, 90))
    assert out.shape == (1, 1, 65, 90) and torch.isfinite(out).all()
    detail, detail_info = load_model(style_path(style).with_name("dnet.safetensors"))
    assert detail_info["loss"] == "detail" and detail(torch.rand(1, 4, 40, 33)).shape == (1, 1, 40, 33)


SHIPPED = Path(__file__).resolve().parent / "data" / "shipped-model"


def test_the_shipped_models_relief_is_unchanged(tmp_path):
    # The stored EXR was written by relief-predict with the v3.8 default model (2026-12-24, the
    # soup of a run's three SNets; v3.7's, 0.043 of the depth away at most, before) and SNet's
    # mirrored pass (v3.4 without it 0.11 away), the stand on the background solved in
    # float32: the body canvases of both persons (the pose model's; no face is
    # meshed at this size), SNet at 384x288 (1.5x the training size), standing on the background, DNet at
    # 400x300, fused. Any change to reading, resizing, the networks, the fusion or the
    # export shows here; a new shipped model rewrites it. The composition (issue 24, tested
    # in tests/test_compose.py) is off, as it was when the file was written.
    result = CliRunner().invoke(
        predict,
        [str(SHIPPED / "three-persons.png"), "--out", str(tmp_path), "--formats", "exr", "--frame-edges", "keep",
         "--scale-percentile", "0", "--edge-angle", "0", "--face-emphasis", "0", "--face-depth", "0"],
        catch_exceptions=False,
    )
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "three-persons.json").read_text())
    assert report["used_detail"] and report["structure_size"] == [384, 288]
    assert report["composition"]["network_canvases"]["bodies_found"] == 2
    ours = read_exr(tmp_path / "three-persons.relief.exr")[0]["Y"]
    expected = read_exr(SHIPPED / "three-persons.expected.exr")[0]["Y"]
    # 1e-5 of the depth (50 nm of 5 mm): torch's CPU kernels round the last float32 bits
    # differently on the processors this project runs on (6.6e-6 of the depth on an AMD EPYC
    # against the machine that wrote the file); any real change is far larger.
    assert np.abs(ours - expected).max() <= 1e-5 * (expected.max() - expected.min())


def test_the_structure_size_enlarges_small_persons_to_their_training_size():
    from relief.predict import MAX_STRUCTURE_SIDE, STRUCTURE_FACTOR, structure_side

    info = {"trained_resolution": 256, "person_height_fraction": {"p10": 0.5, "p50": 0.75, "p90": 0.9}}
    fixed = round(256 * STRUCTURE_FACTOR)

    def mask(rows, cols, top, bottom):
        m = np.zeros((rows, cols), bool)
        m[top:bottom, cols // 3: cols // 2] = True
        return m

    # Framed like the training views, full body to head and shoulders: the fixed rule.
    assert structure_side(mask(1024, 1024, 100, 900), info) == fixed
    assert structure_side(mask(1024, 1024, 20, 1024), info) == fixed
    # Small persons (a fifth of the height) reach the smallest training size: 128 px tall.
    assert structure_side(mask(2000, 3000, 800, 1200), info) == round(3000 * 128 / 400) == 960
    # Persons just under the 10th percentile: never below the fixed rule.
    assert structure_side(mask(1024, 1024, 100, 560), info) == fixed
    # Never above the photo's size or the cap; models without the record keep the fixed rule.
    assert structure_side(mask(200, 300, 150, 170), info) == 300
    assert structure_side(mask(4000, 6000, 1000, 1100), info) == MAX_STRUCTURE_SIDE
    assert structure_side(mask(1024, 1024, 900, 1000), {"trained_resolution": 256}) == fixed


def test_predict_relief_is_arrays_in_arrays_out():
    from relief.predict import load_networks, predict_relief

    networks = load_networks()
    rgb = np.asarray(Image.open(SHIPPED / "three-persons.png").convert("RGB"), np.float32) / 255
    mask = np.asarray(Image.open(SHIPPED / "three-persons.mask.png")) > 127
    out = predict_relief(rgb, mask, networks=networks)
    assert out.height.shape == mask.shape and out.height.dtype == np.float64
    assert (out.height[~mask] == 0).all() and out.height[mask].max() > 0 and out.used_detail
    small = predict_relief(rgb, mask, networks=networks, structure_size=200)
    assert small.structure_size == (200, 150)
    plain = predict_relief(rgb, mask, networks=networks, detail_weight=0.0)
    assert np.abs(plain.height - out.height).max() > 0  # the detail adds something
    with pytest.raises(ValueError, match="same size"):
        predict_relief(rgb[:10], mask, networks=networks)


def test_dnet_still_running_on_a_thread_gives_the_same_relief():
    """DNet's output handed over as a Future that is not done yet (relief-predict's DNet
    thread): predict_relief runs SNet meanwhile, waits for it before the fusion, counts the
    wait as network time, and gives exactly the relief of DNet run in place."""
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor

    from relief.predict import detail_pass, load_networks, predict_relief

    networks = load_networks()
    rgb = np.asarray(Image.open(SHIPPED / "three-persons.png").convert("RGB"), np.float32) / 255
    mask = np.asarray(Image.open(SHIPPED / "three-persons.mask.png")) > 127
    in_place = predict_relief(rgb, mask, networks=networks)
    release = threading.Event()

    def late_detail():
        release.wait(10)
        time.sleep(0.6)  # still running when SNet is done
        return detail_pass(rgb, mask, networks=networks)

    with ThreadPoolExecutor(1) as pool:
        future = pool.submit(late_detail)
        release.set()
        beside = predict_relief(rgb, mask, networks=networks, detail=future)
    assert future.done() and beside.used_detail
    assert np.array_equal(beside.height, in_place.height)
    seconds = beside.seconds
    assert seconds["network"] + seconds["fusion"] >= 0.6  # the whole waited for DNet
    assert seconds["fusion"] < in_place.seconds["fusion"] + 0.25  # the wait is not the fusion's


def test_a_corrupted_model_file_is_refused_by_its_checksum(tmp_path):
    import shutil

    from relief.model import ModelError, load_model, style_path

    for suffix in (".safetensors", ".json"):
        shutil.copy(style_path("l2").with_suffix(suffix), tmp_path / f"snet{suffix}")
    weights = tmp_path / "snet.safetensors"
    data = bytearray(weights.read_bytes())
    data[-100] ^= 0x01  # one bit inside the last tensor
    weights.write_bytes(bytes(data))
    with pytest.raises(ModelError, match="checksum"):
        load_model(weights)


def test_shards_without_recorded_splits_still_train_and_evaluate(model, tmp_path, monkeypatch):
    from relief import shards
    from relief.shards import iter_dataset
    from train.data import Split

    monkeypatch.setattr(shards, "_MANIFEST_SPLITS", None)  # warn in this test whatever ran before

    old = make_training_shards(tmp_path / "v1", scenes=2, views=3, size=48, seed=5, record_split=False)
    new = make_training_shards(tmp_path / "v2", scenes=2, views=3, size=48, seed=5)
    pairs = [(a.meta, b.meta) for a, b in zip(iter_dataset(old), iter_dataset(new))]
    with pytest.warns(UserWarning, match="hdri_manifest.json"):
        old_photos = [Split.train_photos(a) for a, _ in pairs]
    assert old_photos == [Split.train_photos(b) for _, b in pairs]  # the manifest agrees with what was recorded
    result = CliRunner().invoke(evaluate, [str(old), "--model", str(model), "--out", str(tmp_path / "eval")],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "eval" / "eval.json").read_text())
    assert set(report["by_light_split"]) <= {"train", "validation"} and report["photos"] == 6  # one per view


def test_the_default_mesh_of_a_rendered_photo(tmp_path):
    """relief-predict's default mesh: watertight, within its stated error of the height map at
    every pixel, few triangles on the flat background, and the size its JSON states."""
    import shutil
    import subprocess

    from matplotlib.tri import LinearTriInterpolator, Triangulation

    photo = Path(__file__).resolve().parents[1] / "examples" / "photos" / "synthetic-seed114.png"
    result = CliRunner().invoke(predict, [str(photo), "--out", str(tmp_path), "--formats", "exr,stl", "--quiet"])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "synthetic-seed114.json").read_text())["export"]
    mesh = trimesh.load(tmp_path / "synthetic-seed114.stl")
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0 and mesh.body_count == 1
    extent = mesh.bounds[1] - mesh.bounds[0]
    assert np.abs(extent - [report["width_mm"], report["height_mm"], report["thickness_mm"]]).max() <= 0.001
    assert report["mesh_method"] == "adaptive" and report["mesh_max_error_mm"] <= 0.01

    channels, _ = read_exr(tmp_path / "synthetic-seed114.relief.exr")
    heights = next(iter(channels.values())).astype(np.float64)  # mm above the lowest level
    rows, cols = heights.shape
    base = report["base_mm"]
    top = mesh.faces[(mesh.vertices[mesh.faces][:, :, 2] >= base - 1e-6).all(axis=1) & (mesh.face_normals[:, 2] > 1e-6)]
    surface = LinearTriInterpolator(Triangulation(mesh.vertices[:, 0], mesh.vertices[:, 1], top), mesh.vertices[:, 2])
    v, u = np.mgrid[0:rows, 0:cols]
    x = u * report["width_mm"] / (cols - 1)
    y = (rows - 1 - v) * report["height_mm"] / (rows - 1)
    on_mesh = np.asarray(surface(x.ravel(), y.ravel()).filled(np.nan)).reshape(rows, cols)
    assert np.isfinite(on_mesh).all()  # the top covers every pixel centre
    assert np.abs(on_mesh - (heights + base)).max() <= 0.01 + 1e-4  # the stated bound (float32 STL)

    flat = (np.abs(mesh.vertices[top][:, :, 2] - base) < 1e-6).all(axis=1)
    assert flat.sum() <= 0.10 * len(mesh.faces), (flat.sum(), len(mesh.faces))
    assert (heights == 0).mean() > 0.5  # the photo is mostly background, so the bound above means something

    if shutil.which("admesh"):
        checked = subprocess.run(["admesh", str(tmp_path / "synthetic-seed114.stl")], capture_output=True, text=True)
        stats = dict(line.split(":", 1) for line in checked.stdout.splitlines() if ":" in line)
        for key in ("Number of parts", "Degenerate facets", "Edges fixed", "Facets removed", "Facets reversed",
                    "Backwards edges", "Normals fixed"):
            value = next(v for k, v in stats.items() if k.strip() == key).split()[0]
            assert int(value) == (1 if key == "Number of parts" else 0), (key, value)


def test_a_photo_read_ahead_gives_the_same_relief_and_a_bad_one_its_own_error(model, tmp_path, monkeypatch):
    import relief.pipeline as pipeline
    from relief.export import ExportOptions
    from relief.io import InputError
    from relief.predict import PredictConfig

    photos = _folder_with_a_person(tmp_path / "photos", "good.png")
    (photos / "bad.png").write_bytes(b"not a png")
    reads = []

    def counted(read):
        def counting(path, *args):
            reads.append(Path(path).name)
            return read(path, *args)
        return counting

    monkeypatch.setattr(pipeline, "read_photo", counted(pipeline.read_photo))
    monkeypatch.setattr(pipeline, "read_small_photo", counted(pipeline.read_small_photo))
    runner = pipeline.PhotoRunner(PredictConfig(model=str(model), export=ExportOptions(formats=("exr",))))
    try:
        _, in_place = runner.relief(photos / "good.png", tmp_path / "in-place")
        runner.read_ahead(photos / "good.png")
        runner.read_ahead(photos / "bad.png")
        assert set(runner._ahead) == {str(photos / "good.png"), str(photos / "bad.png")}
        _, ahead = runner.relief(photos / "good.png", tmp_path / "ahead")
        # Decoded once ahead and not again in its turn; the bad one's error is raised in its turn.
        assert np.array_equal(in_place, ahead) and reads.count("good.png") == 2
        with pytest.raises(InputError, match="bad.png"):
            runner.relief(photos / "bad.png", tmp_path / "ahead")
        for name in ("a.png", "b.png", "c.png"):  # never asked for: two are held at most
            runner.read_ahead(photos / name)
        assert list(runner._ahead) == [str(photos / "b.png"), str(photos / "c.png")]
    finally:
        runner.close()

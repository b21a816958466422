"""Bad input to relief-predict and relief-from-depth: one line naming the file or option and
the fix, never a traceback, never exit 0 with a wrong result; good inputs still finish.

(The first part of the bad-input matrix; the other commands follow the same convention.)
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytestmark = pytest.mark.slow
BIN = Path(sys.executable).parent
HOPPER = Path(__file__).resolve().parents[1] / "examples" / "photos" / "grace_hopper.jpg"
BUST = Path(__file__).resolve().parents[1] / "examples" / "bust.exr"


def _photo(folder: Path, name: str, size=(96, 128)) -> Path:
    width, height = size
    v, u = np.mgrid[0:height, 0:width]
    mask = ((u - width / 2) / (width * 0.2)) ** 2 + ((v - height / 2) / (height * 0.35)) ** 2 < 1
    rgb = np.where(mask[..., None], [200, 150, 120], [60, 90, 140]).astype(np.uint8)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    Image.fromarray(rgb).save(path)
    Image.fromarray((mask * 255).astype(np.uint8)).save(folder / f"{path.stem}.mask.png")
    return path


def _run(command: str, *args, **kwargs):
    return subprocess.run([str(BIN / command), *map(str, args)], capture_output=True, text=True, **kwargs)


def _no_traceback(result):
    assert "Traceback" not in result.stderr and "Traceback" not in result.stdout, result.stderr


@pytest.mark.parametrize("flags, needle", [
    (["--size-mm", "inf"], "--size-mm must be above 0"),
    (["--size-mm", "-10"], "--size-mm must be above 0"),
    (["--depth-mm", "inf"], "--depth-mm must be above 0"),
    (["--base-mm", "-1"], "--base-mm must be at least 0"),
    (["--max-triangles", "-1"], "--max-triangles must be at least"),
    (["--max-triangles", "10"], "--max-triangles must be at least"),
    (["--light-azimuth", "nan"], "--light-azimuth must be a finite"),
    (["--light-elevation", "95"], "--light-elevation must be above 0"),
    (["--size-mm", "100", "--width-mm", "80"], "not both"),
    (["--formats", "stl,gif"], "unknown output format"),
])
@pytest.mark.parametrize("command", ["relief-predict", "relief-from-depth"])
def test_bad_export_options_are_usage_errors_before_any_work(command, flags, needle, tmp_path):
    source = _photo(tmp_path, "a.png") if command == "relief-predict" else BUST
    out = tmp_path / "out"
    result = _run(command, source, "--out", out, *flags)
    _no_traceback(result)
    assert result.returncode == 2 and needle in result.stderr, result.stderr
    assert not out.exists()  # refused before anything was written


@pytest.mark.parametrize("flags, needle", [
    (["--structure-size", "0"], "--structure-size"),
    (["--structure-size", "-5"], "--structure-size"),
    (["--detail-weight", "nan"], "--detail-weight must be at least 0 and at most 4"),
    (["--detail-model", "missing.safetensors"], "does not exist"),
    (["--mask-dir", "no-such-folder"], "does not exist"),
])
def test_bad_predict_options_are_usage_errors(flags, needle, tmp_path):
    result = _run("relief-predict", _photo(tmp_path, "a.png"), "--out", tmp_path / "out", *flags)
    _no_traceback(result)
    assert result.returncode == 2 and needle in result.stderr, result.stderr


def test_cuda_without_a_gpu_is_a_usage_error(tmp_path):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    result = _run("relief-predict", _photo(tmp_path, "a.png"), "--out", tmp_path / "out", "--device", "cuda")
    _no_traceback(result)
    assert result.returncode == 2 and "no CUDA GPU" in result.stderr


def test_same_stems_missing_paths_and_good_photos_in_one_batch(tmp_path):
    photos = tmp_path / "photos"
    _photo(photos, "x.jpg")
    _photo(photos, "x.png")  # the same stem: its outputs would overwrite x.jpg's
    _photo(photos, "good.png")
    out = tmp_path / "out"
    result = _run("relief-predict", photos, tmp_path / "nowhere.jpg", "--out", out, "--formats", "exr")
    _no_traceback(result)
    assert result.returncode == 1
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert any("x.png: has the same name as" in e and "rename one" in e for e in errors), errors
    assert any("nowhere.jpg: no such file or folder" in e for e in errors), errors
    assert "2 of 4 photo(s) done, 2 failed" in result.stderr
    assert (out / "x.relief.exr").exists() and (out / "good.json").exists()
    report = (out / "relief-predict.json").read_text()
    assert '"failed"' in report and '"done"' in report


def test_image_files_that_are_not_read_are_named_not_passed_over(tmp_path):
    """An iPhone's HEIC, a GIF and a camera raw file beside the photos each get one line with
    the fix; a BMP is read like the others."""
    photos = tmp_path / "photos"
    _photo(photos, "good.jpg")
    _photo(photos, "scan.bmp")
    (photos / "IMG_0042.HEIC").write_bytes(b"\x00\x00\x00\x18ftypheic")
    Image.new("RGB", (64, 64)).save(photos / "wave.gif")
    (photos / "DSC_0001.NEF").write_bytes(b"II*\x00")
    out = tmp_path / "out"
    result = _run("relief-predict", photos, "--out", out, "--formats", "exr")
    _no_traceback(result)
    assert result.returncode == 1
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert any("IMG_0042.HEIC: HEIC files are not read; save it as JPEG" in e for e in errors), errors
    assert any("wave.gif: GIF files are not read; save it as PNG" in e for e in errors), errors
    assert any("DSC_0001.NEF: NEF files are not read; develop the camera raw file" in e for e in errors), errors
    assert "2 of 5 photo(s) done, 3 failed" in result.stderr
    assert (out / "good.relief.exr").exists() and (out / "scan.relief.exr").exists()
    # Named on its own, a HEIC gets the same line.
    alone = _run("relief-predict", photos / "IMG_0042.HEIC", "--out", tmp_path / "out2")
    assert alone.returncode == 1 and "HEIC files are not read" in alone.stderr


def test_output_folder_inside_the_input_is_not_read_back(tmp_path):
    photos = tmp_path / "photos"
    _photo(photos, "a.png")
    for _ in range(2):
        result = _run("relief-predict", photos, "--out", photos, "--formats", "exr,png")
        _no_traceback(result)
        assert result.returncode == 0 and "1 of 1 photo(s) done" in result.stderr, result.stderr


def test_an_unwritable_output_folder_is_refused_in_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for command, source in (("relief-predict", _photo(tmp_path, "a.png")), ("relief-from-depth", BUST)):
        result = _run(command, source, "--out", blocker / "out")
        _no_traceback(result)
        assert result.returncode == 2 and "--out" in result.stderr and "cannot write there" in result.stderr


@pytest.mark.parametrize("damage", ["truncate", "flip-header", "zero"])
def test_a_corrupt_model_is_one_line(damage, tmp_path):
    from relief.model import style_path

    for suffix in (".safetensors", ".json"):
        shutil.copy(style_path("l2").with_suffix(suffix), tmp_path / f"m{suffix}")
    weights = tmp_path / "m.safetensors"
    data = bytearray(weights.read_bytes())
    data = {"truncate": data[: len(data) // 2], "zero": bytearray(), "flip-header": data[:8] + b"{" * 4 + data[12:]}[
        damage
    ]
    weights.write_bytes(bytes(data))
    result = _run("relief-predict", _photo(tmp_path, "a.png"), "--out", tmp_path / "out", "--model", weights)
    _no_traceback(result)
    assert result.returncode == 1 and "m.safetensors" in result.stderr
    assert len([line for line in result.stderr.splitlines() if line.strip()]) == 1, result.stderr


def test_automatic_masks_leave_no_log_noise(tmp_path):
    result = _run("relief-predict", HOPPER, "--out", tmp_path / "out", "--formats", "png")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [f"1 of 1 photo(s) done, 0 failed; outputs in {tmp_path / 'out'}"], lines
    noisy = _run("relief-predict", HOPPER, "--out", tmp_path / "out2", "--formats", "png", "--verbose")
    assert noisy.returncode == 0 and len(noisy.stderr.splitlines()) > 1


def test_a_full_disk_fails_the_photo_cleanly_and_the_batch_goes_on(tmp_path):
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("this machine does not allow mounting a tmpfs")
    try:
        photos = tmp_path / "photos"
        _photo(photos, "big.png", size=(1400, 1000))  # its STL does not fit in 600 kB
        _photo(photos, "small.png", size=(64, 48))
        result = _run("relief-predict", photos, "--out", disk, "--formats", "exr,stl", "--max-triangles", "0")
        _no_traceback(result)
        assert result.returncode == 1 and "cannot write the outputs" in result.stderr, result.stderr
        assert not list(disk.glob("big.*")), list(disk.iterdir())  # complete or absent
        assert not list(disk.glob(".*partial*"))
        assert (disk / "small.json").exists()
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def _dome_shards(root: Path, **kwargs) -> Path:
    from synthetic_shards import make_training_shards

    return make_training_shards(root, **kwargs)


def test_maps_that_are_not_height_maps_are_one_line(tmp_path):
    maps = tmp_path / "maps"
    maps.mkdir()
    np.save(maps / "complex.npy", np.ones((20, 20), np.complex64))
    shutil.copy(BUST, maps / "good.exr")
    (maps / "truncated.exr").write_bytes(BUST.read_bytes()[:400])
    depth = np.full((20, 20), 2.0, np.float32)
    np.save(maps / "dot.npy", depth)
    mask = np.zeros((20, 20), np.uint8)
    mask[5, 5] = 255
    Image.fromarray(mask).save(maps / "dot.mask.png")
    result = _run("relief-from-depth", *sorted(maps.glob("*.exr")), maps / "complex.npy", maps / "dot.npy",
                  "--out", tmp_path / "out", "--pixel-size", "0.01", "--formats", "exr")
    _no_traceback(result)
    assert result.returncode == 1
    text = result.stderr
    assert "complex.npy: holds complex numbers" in text
    assert "truncated.exr: cannot be read (the file is truncated or not an EXR file)" in text
    assert "dot.mask.png: mask covers only 1 pixel(s)" in text
    assert "OpenEXR" not in text and "list index" not in text
    assert "1 of 4 map(s) done" in text and (tmp_path / "out" / "good.json").exists()


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--pixel-size", "0"], "--pixel-size"),
        (["--pixel-size", "inf"], "--pixel-size"),
        (["--alpha", "-1"], "--alpha"),
    ],
)
def test_bad_from_depth_options(flags, needle, tmp_path):
    result = _run("relief-from-depth", BUST, "--out", tmp_path / "out", *flags)
    _no_traceback(result)
    assert result.returncode == 2 and needle in result.stderr


def test_relief_eval_refuses_a_bomb_member_and_a_bad_shard_in_one_line(tmp_path):
    import io
    import json
    import tarfile

    data = _dome_shards(tmp_path / "data", scenes=1, views=2, size=32)
    shard = next(data.glob("*.tar"))
    from bad_inputs import bomb_png_bytes

    # Replace the first mask member by a PNG that claims 100000 x 100000 pixels.
    bomb = bomb_png_bytes()
    members = []
    with tarfile.open(shard) as tar:
        for info in tar:
            payload = tar.extractfile(info).read()
            members.append((info, bomb if info.name.endswith("v00.mask.png") else payload))
    with tarfile.open(shard, "w", format=tarfile.USTAR_FORMAT) as tar:
        for info, payload in members:
            info.size = len(payload)
            tar.addfile(info, io.BytesIO(payload))
    # The index is made to match, so that the bomb is met by the decoder, not by the size check.
    index_path = shard.with_name(shard.stem + ".index.json")
    index = json.loads(index_path.read_text())
    index["tar_size"] = shard.stat().st_size
    index_path.write_text(json.dumps(index))
    # A network without canvases (the shipped one takes them, and would first ask for
    # relief-canvas's files): the bad member is what this is about.
    from dataclasses import asdict

    from relief.model import save_model
    from relief.networks import build_network
    from train.losses import LossParams

    model, _ = save_model(tmp_path / "model" / "snet-l2", build_network("tiny-dome"), "tiny-dome",
                          {"stage": "snet-l2", "style": "l2", "loss": "l2", "trained_resolution": 32,
                           "loss_params": asdict(LossParams())})
    result = _run("relief-eval", data, "--out", tmp_path / "eval", "--model", model)
    _no_traceback(result)
    assert result.returncode == 1 and "cannot be decoded" in result.stderr
    assert "decompression bomb" in result.stderr or "larger than any sample" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_training_skips_a_sample_that_lost_a_member(tmp_path):
    import json as json_module

    from relief.shards import iter_raw_samples, missing_members

    data = _dome_shards(tmp_path / "data", scenes=1, views=2, size=32)
    key, members = next(iter_raw_samples(next(data.glob("*.tar"))))
    assert missing_members(members) == []
    del members["mask.png"]
    assert missing_members(members) == ["mask.png"]
    assert missing_members({"json": json_module.dumps({"illuminations": [{}]}).encode()}) == [
        "mask.png",
        "photo0.png",
        "depth.exr",
    ]


@pytest.mark.parametrize("flags, needle", [(["--batch-size", "0"], "--batch-size"), (["--crop", "0"], "--crop"),
                                           (["--device", "cuda"], "--device")])
def test_bad_train_options_are_usage_errors(flags, needle, tmp_path):
    import torch

    if needle == "--device" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    data = _dome_shards(tmp_path / "data", scenes=2, views=2, size=32)
    result = _run("relief-train", data, "--out", tmp_path / "run", *flags)
    _no_traceback(result)
    assert result.returncode == 2 and needle in result.stderr, result.stderr


@pytest.mark.parametrize("flags, needle", [(["--views", "0"], "--views"), (["--scenes", "0"], "--scenes"),
                                           (["--samples", "0"], "--samples")])
def test_bad_build_options_are_usage_errors(flags, needle, tmp_path):
    args = ["--scenes", "1", *flags] if "--scenes" not in flags else flags
    result = _run("datagen", "build", "--out", tmp_path / "out", *args)
    _no_traceback(result)
    assert result.returncode == 2 and needle in result.stderr, result.stderr


def test_killed_runs_leave_only_complete_outputs_after_a_rerun(tmp_path):
    import random
    import signal
    import time

    photos = tmp_path / "photos"
    for k in range(4):
        _photo(photos, f"p{k}.png", size=(400, 300))
    out = tmp_path / "out"
    args = [
        str(BIN / "relief-predict"),
        str(photos),
        "--out",
        str(out),
        "--formats",
        "exr,png,stl",
        "--max-triangles",
        "0",
    ]
    chance = random.Random(7)
    for _ in range(3):  # killed at random moments
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(chance.uniform(1.0, 6.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    for json_file in out.glob("p*.json"):  # whatever has its JSON is complete
        stem = json_file.name[:-5]
        assert all((out / f"{stem}{end}").exists() for end in (".relief.exr", ".relief.png", ".stl", ".mask.png"))
    result = subprocess.run(args, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert not list(out.glob(".*partial*"))
    for k in range(4):
        assert all(
            (out / f"p{k}{end}").exists() for end in (".json", ".relief.exr", ".relief.png", ".stl", ".mask.png")
        )


@pytest.mark.slow
@pytest.mark.parametrize("size", [(3600, 720), (6000, 600), (4000, 32), (32, 4000), (32, 40000)])
def test_a_panorama_or_a_strip_in_a_batch_of_three_ends_cleanly(size, tmp_path):
    # Real processes: OpenCV's HOG detector crashed the whole process on such photos.
    source = Image.open(HOPPER).convert("RGB")
    odd = tmp_path / "in" / f"odd-{size[0]}x{size[1]}.png"
    odd.parent.mkdir(parents=True)
    source.resize(size).save(odd)
    first, last = _photo(tmp_path / "in", "a.png"), _photo(tmp_path / "in", "z.png")
    result = _run("relief-predict", first, odd, last, "--out", tmp_path / "out", "--formats", "exr")
    _no_traceback(result)
    assert result.returncode in (0, 1) and result.returncode != -11, result.stderr
    assert (tmp_path / "out" / "a.json").exists() and (tmp_path / "out" / "z.json").exists()
    if result.returncode == 1:  # the odd photo was refused in one line naming it
        errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
        assert len(errors) == 1 and odd.name in errors[0], result.stderr


@pytest.mark.slow
def test_ctrl_c_ends_with_130_and_leaves_only_complete_outputs(tmp_path):
    import signal
    import time

    # A batch long enough (about a minute) that the signal always lands inside it.
    photos = [_photo(tmp_path / "in", f"p{k:03d}.png", size=(480, 640)) for k in range(150)]
    out = tmp_path / "out"
    # A shell's background jobs inherit SIGINT ignored (as when the suite itself runs under
    # nohup ... &), and Python then keeps ignoring it: the command gets the default back, as
    # from a terminal.
    process = subprocess.Popen([str(BIN / "relief-predict"), *map(str, photos), "--out", str(out), "--formats",
                                "exr,stl"], stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 600  # a loaded machine may take minutes to load torch
    while time.monotonic() < deadline and not list(out.glob("*.json")):
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=600)
    assert process.returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr, stderr
    for report in out.glob("p*.json"):  # every photo with a report is complete
        assert (out / f"{report.stem}.relief.exr").exists() and (out / f"{report.stem}.stl").exists()
    stems = {path.name.split(".")[0] for path in out.iterdir() if path.name.startswith("p")}
    assert all((out / f"{stem}.json").exists() for stem in stems), sorted(out.iterdir())

"""relief-train end to end on tiny synthetic shards: overfit, resume, DDP, refusals, corrupt data."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from synthetic_shards import make_training_shards

pytestmark = pytest.mark.slow
TRAIN = str(Path(sys.executable).with_name("relief-train"))
TINY = ["--snet", "tiny", "--dnet", "tiny", "--crop", "32", "--batch-size", "4", "--workers", "2", "--val-every", "3",
        "--log-every", "1", "--no-progress"]


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    return make_training_shards(tmp_path_factory.mktemp("shards"), scenes=6, views=8, size=32)


def _train(data, out, *extra, check=True):
    return subprocess.run([TRAIN, str(data), "--out", str(out), *TINY, *extra], capture_output=True, text=True,
                          check=check)


def _log(run, kind="loss"):
    """The log's step lines (``loss``) or its end-of-epoch lines (``validation_loss``)."""
    entries = [json.loads(line) for line in (Path(run) / "train-log.jsonl").read_text().splitlines()]
    return [e for e in entries if kind in e]


def test_training_overfits_a_tiny_set(tmp_path):
    data = make_training_shards(tmp_path / "one", scenes=2, views=4, size=32)  # one scene trains, one validates
    run = tmp_path / "run"
    _train(data, run, "--stages", "snet-l2", "--epochs", "150", "--patience", "1000", "--val-every", "2",
           "--workers", "0", "--lr", "3e-3", "--snet", "dnet")
    losses = [e["loss"] for e in _log(run)]
    assert len(losses) == 150 and len(_log(run, "validation_loss")) == 150
    assert np.mean(losses[-10:]) < np.mean(losses[:3]) / 10, (losses[:3], losses[-10:])
    info = json.loads((run / "models" / "snet-l2.json").read_text())
    assert info["style"] == "l2" and info["network"]["variant"] == "dnet" and info["training_data"]["shards"] == 2


def test_a_dome_prior_snet_trains_on_one_dataset_validates_on_another_and_predicts(shards, tmp_path):
    from relief.predict import load_networks, predict_relief

    other = make_training_shards(tmp_path / "other", scenes=2, views=4, size=32, seed=7)
    result = _train(shards, tmp_path / "run", "--stages", "snet-l2", "--epochs", "2", "--snet", "tiny-dome",
                    "--val-data", str(other))
    info = json.loads((tmp_path / "run" / "models" / "snet-l2.json").read_text())
    assert info["network"]["prior"] == "dome" and info["input"].endswith("its dome")
    assert info["training_data"]["shards"] == 6 + 2 and info["training_data"]["validation_shards"] == 2, result.stderr
    assert info["train_config"]["val_data"] == str(other.resolve())
    heights = info["person_height_fraction"]
    assert (
        heights["resolution"] == info["trained_resolution"] == 32
        and 0 < heights["p10"] <= heights["p50"] <= heights["p90"] <= 1
    )
    networks = load_networks(model=tmp_path / "run" / "models" / "snet-l2.safetensors")
    rng = np.random.default_rng(0)
    mask = np.zeros((40, 50), bool)
    mask[5:38, 15:35] = True
    out = predict_relief(rng.random((40, 50, 3), dtype=np.float32), mask, networks=networks)
    assert np.isfinite(out.height).all() and out.height[mask].max() > 0 and (out.height[~mask] == 0).all()
    refused = _train(shards, tmp_path / "bad", "--val-data", str(tmp_path / "missing"), check=False)
    assert refused.returncode == 2 and "--val-data" in refused.stderr


def test_full_schedule_exports_every_style(shards, tmp_path):
    result = _train(shards, tmp_path, "--epochs", "1")
    assert set(json.loads(result.stderr.strip().splitlines()[-1])["validation_loss"]) == {
        "snet-l2",
        "snet-l1",
        "snet-normal",
        "dnet",
    }
    for name in ("snet-l2", "snet-l1", "snet-normal", "dnet"):
        assert (tmp_path / "models" / f"{name}.safetensors").exists()
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set()
    for events in (tmp_path / "tensorboard").rglob("events.out.tfevents.*"):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        tags |= set(accumulator.Tags()["scalars"])
    # Every stage logged its training loss, its learning rate and its validation loss.
    for name in ("snet-l2", "snet-l1", "snet-normal", "dnet"):
        assert {f"{name}/lr", f"{name}/validation_loss"} <= tags and any(t.startswith(f"{name}/loss_") for t in tags)


def test_a_killed_run_resumes_to_the_uninterrupted_result(shards, tmp_path):
    args = ["--stages", "snet-l2,dnet", "--epochs", "3", "--checkpoint-every", "2"]
    _train(shards, tmp_path / "whole", *args)
    proc = subprocess.Popen([TRAIN, str(shards), "--out", str(tmp_path / "cut"), *TINY, *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    last = tmp_path / "cut" / "checkpoints" / "snet-l2" / "last.safetensors"
    deadline = time.time() + 120
    while not last.exists() and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "cut" / "models" / "dnet.safetensors").exists()
    _train(shards, tmp_path / "cut", *args, "--resume")
    for name in ("snet-l2", "dnet"):
        assert (tmp_path / "cut" / "models" / f"{name}.safetensors").read_bytes() == \
            (tmp_path / "whole" / "models" / f"{name}.safetensors").read_bytes(), name


def test_a_cosine_schedule_falls_to_zero_over_the_stage_and_resumes_where_it_stopped(shards, tmp_path):
    from train.schedule import learning_rate

    args = ["--stages", "snet-l2,snet-l1", "--epochs", "2", "--lr", "1e-3", "--lr-schedule", "cosine"]
    _train(shards, tmp_path / "whole", *args)
    _train(shards, tmp_path / "cut", *args, "--max-steps", "5")
    _train(shards, tmp_path / "cut", *args, "--resume")
    for name in ("snet-l2", "snet-l1"):
        assert (tmp_path / "cut" / "models" / f"{name}.safetensors").read_bytes() == \
            (tmp_path / "whole" / "models" / f"{name}.safetensors").read_bytes(), name
    for name in ("snet-l2", "snet-l1"):  # each stage falls from --lr on its own
        rates = [(e["step"], e["lr"]) for e in _log(tmp_path / "whole") if e["stage"] == name]
        total = len(rates)
        assert total >= 4 and rates[0] == (1, 1e-3), rates
        assert all(lr == pytest.approx(learning_rate(1e-3, "cosine", step - 1, total)) for step, lr in rates)
        assert all(b < a for (_, a), (_, b) in zip(rates, rates[1:])) and rates[-1][1] < 1e-3 / 10, rates
    constant = tmp_path / "constant"
    _train(shards, constant, "--stages", "snet-l2", "--epochs", "1", "--lr", "1e-3")
    assert {e["lr"] for e in _log(constant)} == {1e-3}
    assert json.loads((constant / "relief-train.json").read_text())["config"]["lr_schedule"] is None


def test_resume_with_another_architecture_is_refused(shards, tmp_path):
    _train(shards, tmp_path, "--stages", "snet-l2", "--epochs", "1")
    result = _train(shards, tmp_path, "--stages", "snet-l2", "--epochs", "1", "--snet", "dnet", "--resume", check=False)
    assert result.returncode != 0 and "another architecture is refused" in result.stderr
    result = _train(shards, tmp_path, "--stages", "snet-l2", "--epochs", "1", check=False)
    assert result.returncode != 0 and "--resume" in result.stderr


def test_corrupt_members_are_skipped_with_a_warning_and_counted(shards, tmp_path):
    from relief.shards import read_index

    data = tmp_path / "data"
    data.mkdir()
    for path in shards.iterdir():
        (data / path.name).write_bytes(path.read_bytes())
    shard = data / "scene-000000.tar"
    member = next(m for m in read_index(shard)["members"] if m["name"] == "s000000_v03.photo0.png")
    raw = bytearray(shard.read_bytes())
    raw[member["offset"] + 40] ^= 0xFF
    shard.write_bytes(bytes(raw))
    result = _train(data, tmp_path / "run", "--stages", "snet-l2", "--epochs", "1", "--workers", "0")
    assert "member s000000_v03.photo0.png fails its checksum; sample s000000_v03 skipped" in result.stderr
    assert _log(tmp_path / "run")[-1]["corrupt"] >= 1
    info = json.loads((tmp_path / "run" / "models" / "snet-l2.json").read_text())
    assert info["validation"]["corrupt_samples_skipped"] >= 1


def test_two_process_torchrun_on_cpu(shards, tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--nproc-per-node",
            "2",
            "--master-port",
            "29731",
            TRAIN,
            str(shards),
            "--out",
            str(tmp_path),
            *TINY,
            "--workers",
            "1",
            "--stages",
            "snet-l2",
            "--epochs",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    weights = tmp_path / "models" / "snet-l2.safetensors"
    assert weights.exists()
    from safetensors.torch import load_file

    assert all(torch.isfinite(t).all() for t in load_file(str(weights)).values() if t.is_floating_point())


def test_a_canvas_network_trains_on_relief_canvas_files_and_refuses_without_them(tmp_path):
    """relief-canvas on tiny shards, then an epoch of real training steps of tiny-canvas;
    a shard rebuilt since its canvases is refused before any work, naming the fix; relief-eval
    scores the trained model with the stored canvases and refuses a shard without them."""
    pytest.importorskip("mediapipe")
    data = make_training_shards(tmp_path / "shards", scenes=6, views=8, size=32)
    refused = _train(data, tmp_path / "none", "--snet", "tiny-canvas", "--stages", "snet-l2", "--max-steps", "2",
                     check=False)
    assert refused.returncode == 2 and "without sound canvases; run relief-canvas" in refused.stderr
    canvas = str(Path(sys.executable).with_name("relief-canvas"))
    subprocess.run([canvas, str(data), "--quiet"], check=True, capture_output=True)
    done = _train(data, tmp_path / "run", "--snet", "tiny-canvas", "--stages", "snet-l2", "--epochs", "1",
                  check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    losses = [entry["loss"] for entry in _log(tmp_path / "run")]
    assert losses and all(np.isfinite(losses))
    # The data loader hands the canvases over with the photo, cropped and flipped alike.
    from relief.canvas_store import ShardCanvases, load_canvases
    from relief.shards import iter_raw_samples
    from train.data import make_item

    shard = sorted(Path(data).rglob("*.tar"))[0]
    key, members = next(iter_raw_samples(shard))
    canvas = ShardCanvases().photo(shard, key, 0)
    assert canvas.shape == (4, 32, 32) and load_canvases(shard)[1]["version"] >= 2
    from relief.shards import decode_sample

    # A canvas that is the sample's own mask must come out as the item's mask, crop and flip.
    mask = (decode_sample(key, members).mask > 0).astype(np.float32)
    moved = 0  # items whose window is not the top-left one (random crops, some flipped)
    for seed in range(8):
        item = make_item(members, key, 0, crop=16, rng=np.random.default_rng(seed), canvas=np.stack([mask] * 4))
        assert item["canvas"].shape == (4, 16, 16) and torch.equal(item["canvas"][1], item["mask"][0])
        moved += not torch.equal(item["canvas"][1], torch.from_numpy(mask[:16, :16]))
    assert moved > 0
    # relief-eval gives the trained model the stored canvases, and refuses a shard without them.
    from relief.canvas_store import canvas_paths

    evaluate = [str(Path(sys.executable).with_name("relief-eval")), str(data), "--model",
                str(tmp_path / "run" / "models" / "snet-l2.safetensors"), "--limit", "4", "--quiet"]
    scored = subprocess.run(evaluate + ["--out", str(tmp_path / "eval")], capture_output=True, text=True)
    assert scored.returncode == 0, scored.stderr[-2000:]
    assert json.loads((tmp_path / "eval" / "eval.json").read_text())["canvases"]
    canvas_paths(shard)[1].unlink()
    refused = subprocess.run(evaluate + ["--out", str(tmp_path / "eval-without")], capture_output=True, text=True)
    assert refused.returncode == 1 and "has no canvases" in refused.stderr and "takes canvases" in refused.stderr


def test_a_run_starts_from_a_model_file_widened_to_canvases_and_records_it(shards, tmp_path):
    """--init-model: the first SNet stage starts from a model file's weights (a dome network
    widened to its canvas variant gives the same output whatever the canvases); the export
    records what it started from; a model of another network, or none, is refused."""
    from relief.atomic import sha256_of
    from relief.model import load_model
    from train.trainer import start_from

    _train(shards, tmp_path / "first", "--stages", "snet-l2", "--epochs", "2", "--snet", "tiny-dome")
    model = tmp_path / "first" / "models" / "snet-l2.safetensors"
    dome, _ = load_model(model)
    same, widened = start_from(model, "tiny-dome").eval(), start_from(model, "tiny-canvas").eval()
    inputs, canvas = torch.rand(1, 5, 32, 32), torch.rand(1, 4, 32, 32) * 20
    with torch.no_grad():
        assert torch.equal(dome(inputs), same(inputs))
        assert torch.equal(dome(inputs), widened(torch.cat([inputs, canvas], dim=1)))
    _train(shards, tmp_path / "second", "--stages", "snet-l2", "--epochs", "1", "--snet", "tiny-dome",
           "--init-model", str(model))
    info = json.loads((tmp_path / "second" / "models" / "snet-l2.json").read_text())
    assert info["started_from"]["weights_sha256"] == sha256_of(model) and info["started_from"]["variant"] == "tiny-dome"
    assert info["train_config"]["init_model"] == str(model.resolve())
    # The same seed and data order: started from trained weights, the first step's loss is lower.
    assert _log(tmp_path / "second")[0]["loss"] < _log(tmp_path / "first")[0]["loss"]
    other = _train(shards, tmp_path / "other", "--stages", "snet-l2", "--epochs", "1", "--snet", "tiny",
                   "--init-model", str(model), check=False)
    assert other.returncode == 1 and "does not fit --snet tiny" in other.stderr, other.stderr[-1000:]
    missing = _train(shards, tmp_path / "missing", "--init-model", str(tmp_path / "none.safetensors"), check=False)
    assert missing.returncode == 2 and "--init-model" in missing.stderr


def test_the_init_model_is_hashed_when_the_run_starts(shards, tmp_path):
    """The init model's SHA-256 is recorded in the run's config at the start: replaced before
    a resume, the file is refused; the export names the weights the run started from."""
    import shutil

    from relief.atomic import sha256_of
    from train.trainer import _check_same

    _train(shards, tmp_path / "first", "--stages", "snet-l2", "--epochs", "1", "--snet", "tiny-dome")
    _train(shards, tmp_path / "other", "--stages", "snet-l2", "--epochs", "1", "--snet", "tiny-dome", "--seed", "1")
    start = tmp_path / "start"
    start.mkdir()
    for suffix in (".safetensors", ".json"):
        shutil.copy(tmp_path / "first" / "models" / f"snet-l2{suffix}", start / f"snet-l2{suffix}")
    first_sha = sha256_of(start / "snet-l2.safetensors")
    args = ("--stages", "snet-l2", "--epochs", "1", "--snet", "tiny-dome", "--init-model", str(start / "snet-l2.json"))
    _train(shards, tmp_path / "run", *args, "--max-steps", "1")
    assert json.loads((tmp_path / "run" / "config.json").read_text())["init_model_sha256"] == first_sha
    # Replaced between the start and the resume: refused, naming the setting.
    for suffix in (".safetensors", ".json"):
        shutil.copy(tmp_path / "other" / "models" / f"snet-l2{suffix}", start / f"snet-l2{suffix}")
    refused = _train(shards, tmp_path / "run", *args, "--resume", check=False)
    assert refused.returncode == 1 and "init_model_sha256" in refused.stderr, refused.stderr[-1000:]
    # Put back, the run resumes and its model names the first weights.
    for suffix in (".safetensors", ".json"):
        shutil.copy(tmp_path / "first" / "models" / f"snet-l2{suffix}", start / f"snet-l2{suffix}")
    _train(shards, tmp_path / "run", *args, "--resume")
    info = json.loads((tmp_path / "run" / "models" / "snet-l2.json").read_text())
    assert info["started_from"]["weights_sha256"] == first_sha
    # A run saved before the setting existed resumes (the setting absent there, None here).
    saved = json.loads((tmp_path / "first" / "config.json").read_text())
    _check_same({k: v for k, v in saved.items() if k != "init_model_sha256"}, saved, tmp_path)
    with pytest.raises(Exception, match="init_model_sha256"):
        _check_same(saved, {**saved, "init_model_sha256": first_sha}, tmp_path)

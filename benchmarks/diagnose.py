"""What limits the structure network: a learning curve, a capacity sweep and the dome prior.

Every run trains SNet's first stage (L2s) with ``relief-train`` on the first N scenes of a
dataset (its last ``--val-scenes`` scenes validate every run) for the same number of training
samples (so the curve measures what more scenes give at a fixed compute budget), then
scores it with ``relief-eval`` on a held-out dataset (other seed, validation lights). Runs:

- learning curve: ``snet-dome`` on 1/8, 1/4, 1/2 and all of the scenes;
- capacity: ``snet-dome-s``, ``snet-dome`` and ``snet-dome-l`` on all scenes, each with its
  SNet inference time at 1024x1024 (goal: at most 1.0 s on 2 cores);
- prior: ``snet`` (no dome prior) on all scenes.

Every finished run is kept (``OUT/<run>/eval/eval.json``), so a rerun after a stop goes on
with the next. Prints a markdown table and writes ``OUT/diagnose.json`` and
``OUT/learning-curve.png``.

    python benchmarks/diagnose.py data/v2-256 data/v2-heldout --out runs/diag [--samples 3000]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

from relief.networks import build_network
from relief.shards import list_shards, read_index

BIN = Path(sys.executable).parent


def subset(data: Path, shards: slice, out: Path, name: str) -> Path:
    """A folder ``out/name`` of links to ``shards`` of ``data`` (and its build record)."""
    folder = out / name
    if not folder.exists():
        part = folder.with_name(folder.name + ".part")
        shutil.rmtree(part, ignore_errors=True)
        part.mkdir(parents=True)
        for shard in list_shards(data)[shards]:
            for path in (shard, shard.with_name(shard.stem + ".index.json")):
                (part / path.name).symlink_to(path.resolve())
        for record in ("build.json", "datagen-build.json"):
            if (data / record).exists():
                shutil.copy(data / record, part / record)
        part.rename(folder)
    return folder


def inference_seconds(variant: str) -> float:
    """Median of 3 SNet forward passes on a 1024x1024 input (eval mode, 2 threads)."""
    net = build_network(variant).eval()
    x = torch.rand(1, net.in_channels, 1024, 1024)
    times = []
    with torch.no_grad():
        net(x)
        for _ in range(3):
            started = time.perf_counter()
            net(x)
            times.append(time.perf_counter() - started)
    return float(np.median(times))


def run(name: str, variant: str, data: Path, val: Path, heldout: Path, out: Path, samples: int, crop: int) -> dict:
    """Train one configuration for about ``samples`` training samples, then evaluate it."""
    folder = out / name
    report = folder / "eval" / "eval.json"
    train_samples = sum(len(read_index(s)["samples"]) for s in list_shards(data))
    epochs = max(1, round(samples / train_samples))
    timing = folder / "train-seconds.json"
    if not timing.exists():
        started = time.perf_counter()
        command = [str(BIN / "relief-train"), str(data), "--out", str(folder / "train"), "--stages", "snet-l2",
                   "--snet", variant, "--epochs", f"snet-l2={epochs}", "--crop", str(crop), "--val-data", str(val),
                   "--patience", "100", "--workers", "2", "--checkpoint-every", "100"]
        if (folder / "train" / "config.json").exists():
            command.append("--resume")
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        timing.write_text(json.dumps(time.perf_counter() - started))
    if not report.exists():
        subprocess.run([str(BIN / "relief-eval"), str(heldout), "--out", str(folder / "eval"), "--model",
                        str(folder / "train" / "models" / "snet-l2.safetensors"), "--limit", "1000"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    summary = json.loads(report.read_text())
    summary["train_seconds"] = json.loads(timing.read_text())
    model, dome = summary["summary"]["model"], summary["summary"]["dome (best)"]
    log = [json.loads(line) for line in (folder / "train" / "train-log.jsonl").read_text().splitlines()]
    losses = [entry["loss"] for entry in log if "loss" in entry]
    info = json.loads((folder / "train" / "models" / "snet-l2.json").read_text())
    return {"run": name, "variant": variant, "scenes": len(list_shards(data)), "epochs": epochs,
            "samples": epochs * train_samples,
            "parameters": sum(p.numel() for p in build_network(variant).parameters()),
            "train_loss": float(np.mean(losses[-max(1, len(losses) // 5):])),
            "validation_loss": info["validation"]["loss"], "train_minutes": summary["train_seconds"] / 60,
            "angular_error_deg": model["angular_error_deg"], "within_10deg": model["within_10deg"],
            "shaded_ssim": model["shaded_ssim"], "bandpass_corr": model["bandpass_corr"],
            "dome_best_angular_error_deg": dome["angular_error_deg"],
            "dome_global_angular_error_deg": summary["summary"]["dome (global)"]["angular_error_deg"],
            "photos": summary["photos"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("heldout", type=Path)
    parser.add_argument("--out", type=Path, default=Path("runs/diag"))
    parser.add_argument("--samples", type=int, default=2000, help="training samples per run")
    parser.add_argument("--crop", type=int, default=192)
    parser.add_argument("--val-scenes", type=int, default=5, help="the last scenes of DATA, validating every run")
    args = parser.parse_args()
    torch.set_num_threads(2)
    args.out.mkdir(parents=True, exist_ok=True)
    timings_path = args.out / "inference.json"
    if not timings_path.exists():  # measured first, before any training shares the cores
        timings = {v: inference_seconds(v) for v in ("snet-dome-s", "snet-dome", "snet-dome-l", "snet")}
        timings_path.write_text(json.dumps(timings, indent=2))
    timings = json.loads(timings_path.read_text())
    total = len(list_shards(args.data)) - args.val_scenes
    val = subset(args.data, slice(total, None), args.out, "data-val")
    # The runs that decide the main training's network first, then the rest of the curve.
    curve = [(f"curve-{n}", "snet-dome", n) for n in (total // 8, total // 4, total // 2, total)]
    plan = [curve[0], curve[3], ("capacity-l", "snet-dome-l", total), ("no-prior", "snet", total), curve[1], curve[2],
            ("capacity-s", "snet-dome-s", total)]
    rows = []
    for name, variant, count in plan:
        data = subset(args.data, slice(0, count), args.out, f"data-{count}")
        row = run(name, variant, data, val, args.heldout, args.out, args.samples, args.crop)
        row["inference_1024_s"] = timings.get(variant)
        rows.append(row)
        print(json.dumps(row), flush=True)
    (args.out / "diagnose.json").write_text(json.dumps(rows, indent=2))
    print(
        "| run | SNet | scenes | epochs (samples) | parameters | train loss | val loss | minutes | "
        "angular error (deg) | "
        "within 10 deg | shaded SSIM | band-pass | dome (best) | dome (global) | 1024 px (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['run']} | {r['variant']} | {r['scenes']} | {r['epochs']} ({r['samples']}) | "
            f"{r['parameters'] / 1e6:.2f} M | "
            f"{r['train_loss']:.3f} | {r['validation_loss']:.3f} | {r['train_minutes']:.1f} | "
            f"{r['angular_error_deg']:.2f} | {100 * r['within_10deg']:.1f}% | {r['shaded_ssim']:.3f} | "
            f"{r['bandpass_corr']:.3f} | {r['dome_best_angular_error_deg']:.2f} | "
            f"{r['dome_global_angular_error_deg']:.2f} | {r['inference_1024_s']:.2f} |"
        )
    plot(rows, args.out / "learning-curve.png")


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    curve = sorted((r for r in rows if r["run"].startswith("curve-")), key=lambda r: r["scenes"])
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    scenes = [r["scenes"] for r in curve]
    axes[0].plot(scenes, [r["angular_error_deg"] for r in curve], "o-", label="snet-dome (held out)")
    for r in curve:
        axes[0].annotate(f"{r['samples']} samples", (r["scenes"], r["angular_error_deg"]), fontsize=7,
                         textcoords="offset points", xytext=(0, 6), ha="center")
    axes[0].axhline(curve[0]["dome_best_angular_error_deg"], color="grey", ls="--", label="dome (best scale)")
    axes[0].axhline(curve[0]["dome_global_angular_error_deg"], color="grey", ls=":", label="dome (global scale)")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("training scenes")
    axes[0].set_ylabel("mean angular error (deg)")
    axes[0].legend(fontsize=7)
    axes[1].plot(scenes, [r["train_loss"] for r in curve], "o-", label="training loss")
    axes[1].plot(scenes, [r["validation_loss"] for r in curve], "s-", label="validation loss (5 fixed scenes)")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("training scenes")
    axes[1].set_ylabel("L2s")
    axes[1].legend(fontsize=7)
    for axis in axes:
        axis.set_xticks(scenes, [str(n) for n in scenes])
        axis.minorticks_off()
    figure.suptitle("SNet L2s stage at a fixed budget of about 2,000 training samples (whole epochs)", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


if __name__ == "__main__":
    main()

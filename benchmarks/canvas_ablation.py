"""The canvases' ablation at equal training budget (issue 25): dome only, + body canvas,
+ face canvas, both.

Over a shard folder with relief-canvas's files (default data/v3-256): its first
``--train-scenes`` scenes train and the next ``--val-scenes`` are held out. Every arm trains
SNet's L2 stage from the same seed, on the same crops, for the same epochs (relief-train),
then relief-eval scores it on the held-out scenes; the shipped model is scored beside them.
The arms:

- ``dome``: ``snet-dome`` (the v2 model's variant), no canvas;
- ``body``: ``snet-canvas-body``, the body canvas only;
- ``face``: ``snet-canvas-face``, the face canvas only;
- ``both``: ``snet-canvas``, both.

Resumable: rerun the same command; finished arms are not retrained and finished
evaluations not redone (a run folder holding other settings is refused by relief-train).
Prints and writes ``OUT/ablation.md``: angular error, its ratio to the silhouette dome's
(the same photos, the better of relief-eval's two dome baselines), within 10 degrees and
its ratio, shaded SSIM,
band-pass correlation, and the angular error by framing.

    python benchmarks/canvas_ablation.py [DATA] [--out runs/ablation] [--train-scenes 50]
        [--val-scenes 6] [--epochs 8] [--crop 192] [--limit 120] [--arms dome,body,face,both]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from relief.atomic import write_bytes_atomic
from relief.canvas_store import canvas_paths, canvas_problem
from relief.shards import list_shards

ROOT = Path(__file__).resolve().parents[1]
ARMS = {"dome": "snet-dome", "body": "snet-canvas-body", "face": "snet-canvas-face", "both": "snet-canvas"}
STAGE = "snet-l2"
BIN = Path(sys.executable).parent


def link_folder(shards: list[Path], folder: Path) -> Path:
    """``folder`` holding links to ``shards``, their indexes and canvases (made once)."""
    folder.mkdir(parents=True, exist_ok=True)
    for shard in shards:
        for path in (shard, shard.with_name(shard.stem + ".index.json"), *canvas_paths(shard)):
            link = folder / path.name
            if not link.is_symlink():
                link.symlink_to(path.resolve())
    return folder


def run(command: list) -> None:
    print("$", " ".join(map(str, command)), flush=True)
    subprocess.run([str(c) for c in command], check=True)


def train_arm(arm: str, train: Path, val: Path, out: Path, args) -> Path:
    """The arm's SNet model file, trained (or resumed) by relief-train."""
    run_dir = out / arm
    model = run_dir / "models" / f"{STAGE}.safetensors"
    if not model.exists():
        run([BIN / "relief-train", train, "--val-data", val, "--out", run_dir, "--stages", STAGE,
             "--epochs", args.epochs, "--crop", args.crop, "--snet", ARMS[arm], "--seed", args.seed, "--quiet",
             *(["--resume"] if (run_dir / "config.json").exists() else [])])
    return model


def evaluate(name: str, val: Path, out: Path, model: Path | None, limit: int) -> dict:
    """relief-eval's report on the held-out scenes (made once)."""
    report = out / f"eval-{name}" / "eval.json"
    if not report.exists():
        run([BIN / "relief-eval", val, "--out", report.parent, "--limit", limit, "--quiet",
             *(["--model", model] if model else [])])
    return json.loads(report.read_text())


def best_dome(summary: dict) -> dict:
    """The better of relief-eval's two dome baselines (global scale, best per-photo scale)."""
    return min((v for k, v in summary.items() if k.startswith("dome")), key=lambda v: v["angular_error_deg"])


def table(reports: dict[str, dict]) -> str:
    framings = sorted({f for r in reports.values() for f in r["by_framing"]})
    lines = ["| arm | angular error (deg) | x dome | within 10 deg | x dome | shaded SSIM | band-pass corr. | "
             + " | ".join(f"{f} (deg)" for f in framings) + " |",
             "|---|---|---|---|---|---|---|" + "---|" * len(framings)]
    for name, report in reports.items():
        model, dome = report["summary"]["model"], best_dome(report["summary"])
        by = [report["by_framing"].get(f, {}).get("model", {}).get("angular_error_deg") for f in framings]
        ratio = model["angular_error_deg"] / dome["angular_error_deg"]
        lines.append(
            f"| {name} | {model['angular_error_deg']:.2f} | {ratio:.2f} | "
            f"{100 * model['within_10deg']:.1f}% | {model['within_10deg'] / max(dome['within_10deg'], 1e-9):.2f} | "
            f"{model['shaded_ssim']:.3f} | {model['bandpass_corr']:.3f} | "
            + " | ".join("-" if v is None else f"{v:.2f}" for v in by) + " |")
    dome = best_dome(next(iter(reports.values()))["summary"])
    photos = next(iter(reports.values()))["photos"]
    lines.append(f"| silhouette dome (baseline) | {dome['angular_error_deg']:.2f} | 1.00 | "
                 f"{100 * dome['within_10deg']:.1f}% | 1.00 | {dome['shaded_ssim']:.3f} | "
                 f"{dome['bandpass_corr']:.3f} | "
                 + " | ".join("-" for _ in framings) + " |")
    return f"{photos} held-out photos.\n\n" + "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("data", nargs="?", type=Path, default=ROOT / "data" / "v3-256")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "ablation")
    parser.add_argument("--train-scenes", type=int, default=50)
    parser.add_argument("--val-scenes", type=int, default=6)
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--crop", type=int, default=192)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=int, default=120, help="held-out photos scored (one per view)")
    parser.add_argument("--arms", default=",".join(ARMS))
    args = parser.parse_args()
    arms = [a.strip() for a in args.arms.split(",") if a.strip()]
    unknown = [a for a in arms if a not in ARMS]
    if unknown:
        parser.error(f"--arms: unknown {', '.join(unknown)}; choose from {', '.join(ARMS)}")
    shards = list_shards(args.data)
    wanted = args.train_scenes + args.val_scenes
    if len(shards) < wanted:
        sys.exit(f"error: {args.data}: {len(shards)} shards, the ablation needs {wanted}; let datagen build "
                 "add scenes (or lower --train-scenes/--val-scenes)")
    shards = shards[:wanted]
    problems = [p for p in map(canvas_problem, shards) if p]
    if problems and any(ARMS[a] != "snet-dome" for a in arms):
        sys.exit(f"error: {problems[0]} ({len(problems)} of {wanted} shards); run relief-canvas {args.data}")
    # Scenes in order: the shard names sort by scene number, so the held-out scenes are the last.
    train = link_folder(shards[:args.train_scenes], args.out / "data-train")
    val = link_folder(shards[args.train_scenes:], args.out / "data-val")
    reports = {"shipped model": evaluate("shipped", val, args.out, None, args.limit)}
    for arm in arms:
        reports[f"{arm} ({ARMS[arm]})"] = evaluate(arm, val, args.out, train_arm(arm, train, val, args.out, args),
                                                   args.limit)
    text = (f"Canvas ablation: {args.train_scenes} training scenes, {args.val_scenes} held out, {STAGE} "
            f"{args.epochs} epochs at crop {args.crop}, seed {args.seed}; ")
    text += table(reports)
    print(text)
    write_bytes_atomic(args.out / "ablation.md", text.encode())


if __name__ == "__main__":
    main()

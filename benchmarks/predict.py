"""Benchmark of relief-predict: time, peak memory and meshes per photo, and the automatic masks.

1. A photo (examples/photos/grace_hopper.jpg, resized so its long side is 1024 and 2048
   pixels, and to 3000x4000, 12 MP) to relief, STL and preview with the shipped default
   model, as ``relief-predict --formats stl,preview`` does it: wall time split into reading,
   mask (automatic), network (SNet, and DNet above the structure resolution), fusion and
   export (images, mesh, mesh files); triangles and file sizes; peak resident memory. The
   default mesh (adaptive, within 0.01 mm) beside the old default (a 2 M triangle regular
   grid), in the same run. Median of 3 runs after a warm-up (one run for 12 MP). Goals:
   1024 px in at most 1.0 s, 12 MP in at most 6 s (issue 25's goals; 8 s before it). A
   speed probe (:func:`speed_probe`) before and after says how fast the machine was meanwhile.
   The goals were set against v2's job (1.14 s and 5.9 s then); on a machine whose speed
   drifts, ``benchmarks/against_revision.py --rev fc3912d --own-models --recorded 1.14`` runs
   that job beside this one and gives the ratio (goal: at most 0.877).
2. The same relief's mesh written as STL and as 3MF: seconds and bytes (goal: 3MF no slower).
3. ``prusa-slicer --info`` on the 1024 px photo's STL, old and new default: the seconds a
   slicer needs to open it (apt-get install prusa-slicer when missing; skipped without it).
4. Automatic person masks on rendered photos with two or three persons from a shard folder
   (default data/scenes2-256): intersection over union with the true person mask, the
   share of photos where every person was found, and time per photo.

    python benchmarks/predict.py [--data DIR] [--photos 30] [--no-slicer] [--model SNET_FILE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

from relief.export import ExportOptions
from relief.persons import PersonSegmenter
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig

ROOT = Path(__file__).resolve().parents[1]


def peak_rss_mb() -> float:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as handle:  # "5" resets the peak resident size
        handle.write("5")


def speed_probe() -> str:
    """The machine's speed now, from a fixed workload: an untrained DNet (seed 0) on a 512 px
    input and five 1024 px DCTs, median of 5 after a warm-up. This machine's speed drifts by
    up to 1.5x within an hour; the probe printed before and after the timings says how fast
    it was while they ran (it took 41-63 ms and 68-96 ms on 2026-12-24, the 1024 px job
    1.06-1.5 s meanwhile)."""
    import scipy.fft
    import torch

    from relief.networks import build_network

    torch.manual_seed(0)
    network = build_network("dnet").eval()
    x = torch.rand(1, 4, 512, 512).contiguous(memory_format=torch.channels_last)
    grid = np.random.default_rng(0).random((1024, 1024))

    def once() -> tuple[float, float]:
        started = time.perf_counter()
        with torch.inference_mode():
            network(x)
        middle = time.perf_counter()
        for _ in range(5):
            scipy.fft.dctn(grid, type=2)
        return middle - started, time.perf_counter() - middle

    once()
    torch_s, fft_s = np.median([once() for _ in range(5)], axis=0)
    return f"speed probe: network {1000 * torch_s:.0f} ms, DCTs {1000 * fft_s:.0f} ms"


def make_photo(size: tuple[int, int], tmp: Path) -> Path:
    """The example photo resized to ``size`` (width, height), with its aspect ratio for a long side."""
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    path = tmp / f"photo{size[0]}x{size[1]}.png"
    image.resize(size, Image.Resampling.LANCZOS).save(path)
    return path


def photo_timings(runner: PhotoRunner, path: Path, out: Path, repeats: int = 3) -> dict:
    runner.run(path, out)  # warm-up
    runs = []
    for _ in range(repeats):
        reset_peak()
        started = time.perf_counter()
        result = runner.run(path, out)
        runs.append((time.perf_counter() - started, result, peak_rss_mb()))
    wall, result, peak = sorted(runs, key=lambda r: r[0])[len(runs) // 2]
    stl = Path(result.export.files["stl"])
    return {"wall": wall, "seconds": result.seconds, "export": result.export.seconds, "peak_mb": peak,
            "triangles": result.export.triangles, "stl": stl, "stl_mb": stl.stat().st_size / 1e6,
            "error": result.export.mesh_max_error_mm, "structure": result.structure_size, "detail": result.used_detail}


def file_formats(stl: Path) -> str:
    """STL against 3MF for one mesh: seconds to encode and bytes."""
    import trimesh

    from relief.mesh import export_mesh

    mesh = trimesh.load(stl, force="mesh")
    timings = {}
    for fmt in ("stl", "3mf"):
        started = time.perf_counter()
        for _ in range(3):
            data = export_mesh(mesh, fmt)
        timings[fmt] = ((time.perf_counter() - started) / 3, len(data) / 1e6)
    ratio = timings["3mf"][0] / timings["stl"][0]
    return (f"{len(mesh.faces)} triangles: STL {timings['stl'][0]:.3f} s {timings['stl'][1]:.1f} MB, "
            f"3MF {timings['3mf'][0]:.3f} s {timings['3mf'][1]:.1f} MB (3MF/STL time ratio {ratio:.2f})")


def slicer_seconds(stl: Path) -> str:
    slicer = shutil.which("prusa-slicer")
    if slicer is None:
        return "prusa-slicer not installed (apt-get install prusa-slicer)"
    started = time.perf_counter()
    try:
        done = subprocess.run([slicer, "--info", str(stl)], capture_output=True, text=True, timeout=900)
    except subprocess.TimeoutExpired:
        return "did not finish in 900 s"
    seconds = time.perf_counter() - started
    facets = next((line.split("=")[1].strip() for line in done.stdout.splitlines() if "number_of_facets" in line), "?")
    manifold = next(
        (line.split("=")[1].strip() for line in done.stdout.splitlines() if line.startswith("manifold")), "?"
    )
    return f"{seconds:.1f} s (exit {done.returncode}, {facets} facets, manifold {manifold})"


def mask_quality(data: Path, limit: int) -> dict:
    from relief.shards import iter_dataset

    segmenter = PersonSegmenter()
    ious, complete, seconds = [], [], []
    for sample in iter_dataset(data):
        persons = len(sample.meta["persons"])
        visible = len(set(np.unique(sample.mask)) - {0})
        if persons < 2 or visible < 2:
            continue
        truth = sample.mask > 0
        rgb = sample.photos[0].astype(np.float32) / 255
        started = time.perf_counter()
        mask, found = segmenter.segment(rgb)
        seconds.append(time.perf_counter() - started)
        ious.append((mask & truth).sum() / max((mask | truth).sum(), 1))
        complete.append(found >= visible)
        if len(ious) >= limit:
            break
    return {"photos": len(ious), "iou": float(np.mean(ious)), "iou_min": float(np.min(ious)),
            "all_found": float(np.mean(complete)), "seconds": float(np.median(seconds))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "scenes2-256")
    parser.add_argument("--photos", type=int, default=30)
    parser.add_argument("--no-slicer", action="store_true", help="skip the prusa-slicer timings")
    parser.add_argument("--model", type=Path, help="an SNet model file instead of the shipped default")
    args = parser.parse_args()
    model = str(args.model) if args.model else None
    new = PhotoRunner(PredictConfig(model=model, export=ExportOptions(formats=("preview", "stl"))))  # the defaults
    old = PhotoRunner(PredictConfig(model=model, export=ExportOptions(formats=("preview", "stl"), mesh_method="grid")))
    print(f"machine: {os.cpu_count()} cores; model {new.networks.model_id['snet']}; "
          f"structure size by relief.predict.structure_side; {speed_probe()}")
    stls = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for label, size, goal, repeats in (("1024 px", (873, 1024), 1.0, 3), ("2048 px", (1747, 2048), None, 3),
                                           ("12 MP", (3000, 4000), 6.0, 1)):
            path = make_photo(size, tmp)
            for name, runner in (("new default (adaptive)", new), ("old default (grid)", old)):
                r = photo_timings(runner, path, tmp / name.split()[0], repeats)
                split = ", ".join(f"{k} {v:.2f}" for k, v in r["seconds"].items())
                export = ", ".join(f"{k} {v:.2f}" for k, v in r["export"].items())
                target = f" (goal <= {goal} s, ratio {r['wall'] / goal:.2f})" if goal and name.startswith("new") else ""
                error = f", within {r['error']} mm" if r["error"] is not None else ""
                print(
                    f"{label} {size[0]}x{size[1]}, {name}: {r['wall']:.2f} s{target}; {split} s; export: {export} s; "
                    f"{r['triangles']} triangles{error}, STL {r['stl_mb']:.1f} MB; peak memory {r['peak_mb']:.0f} MiB; "
                    f"SNet at {r['structure'][0]}x{r['structure'][1]}, DNet {'yes' if r['detail'] else 'no'}"
                )
                if label == "1024 px":
                    stls[name] = tmp / "keep" / f"{name.split()[0]}.stl"
                    stls[name].parent.mkdir(exist_ok=True)
                    shutil.copy(r["stl"], stls[name])
        for name, stl in stls.items():
            print(f"mesh files of the 1024 px photo, {name}: {file_formats(stl)}")
        print(f"after the timings, {speed_probe()}")
        if not args.no_slicer:
            for name, stl in stls.items():
                print(f"prusa-slicer --info on the 1024 px photo's STL, {name}: {slicer_seconds(stl)}")
    if args.data.exists():
        q = mask_quality(args.data, args.photos)
        print(
            f"automatic masks on {q['photos']} rendered photos with 2-3 persons ({args.data}): mean IoU {q['iou']:.3f} "
            f"(worst {q['iou_min']:.3f}), every person found in {100 * q['all_found']:.0f}%, "
            f"{q['seconds']:.2f} s per photo"
        )


if __name__ == "__main__":
    main()

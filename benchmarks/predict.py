"""Benchmark of relief-predict: time and peak memory per photo, and the automatic masks.

1. A photo (examples/photos/grace_hopper.jpg, resized so its long side is 1024 and then
   2048 pixels) to relief, STL and preview with the shipped default model, as
   ``relief-predict --formats stl,preview`` does it. Wall time split into reading, mask
   (automatic), network (SNet, and DNet above the structure resolution), fusion and export;
   the peak resident memory of the process during the photo. Median of 3 runs after a
   warm-up. Goals: 1024 pixels in at most 2.5 s, 2048 in at most 8 s.
2. Automatic person masks on rendered photos with two or three persons from a shard folder
   (default data/scenes2-256): intersection over union with the true person mask, the
   share of photos where every person was found, and time per photo.

    python benchmarks/predict.py [--data DIR] [--photos 30]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this file's folder leads sys.path and its neighbour datagen.py would
# shadow the datagen package; drop that entry before importing anything.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from relief.export import ExportOptions  # noqa: E402
from relief.masks import PersonSegmenter  # noqa: E402
from relief.cli.predict import PhotoRunner  # noqa: E402
from relief.predict import PredictConfig  # noqa: E402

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


def photo_timings(runner: PhotoRunner, side: int, tmp: Path) -> dict:
    image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
    scale = side / max(image.size)
    path = tmp / f"photo{side}.png"
    image.resize((round(image.width * scale), round(image.height * scale)), Image.Resampling.LANCZOS).save(path)
    out = tmp / "out"  # apart from the photo, so that no saved mask becomes a sidecar
    runner.run(path, out)  # warm-up
    runs = []
    for _ in range(3):
        reset_peak()
        started = time.perf_counter()
        result = runner.run(path, out)
        runs.append((time.perf_counter() - started, result, peak_rss_mb()))
    wall, result, peak = sorted(runs, key=lambda r: r[0])[1]
    return {"side": side, "wall": wall, "seconds": result.seconds, "peak_mb": peak, "triangles": result.export.triangles,
            "structure": result.structure_size, "detail": result.used_detail}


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
    args = parser.parse_args()
    # relief-predict's defaults: a 2 M triangle budget met by a coarser grid.
    runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=("preview", "stl"), max_triangles=2_000_000,
                                                            mesh_method="grid")))
    print(f"machine: {os.cpu_count()} cores; model {runner.networks.model_id['snet']}; "
          f"structure size {runner.networks.default_structure_size}")
    with tempfile.TemporaryDirectory() as tmp:
        for side, goal in ((1024, 2.5), (2048, 8.0)):
            r = photo_timings(runner, side, Path(tmp))
            split = ", ".join(f"{k} {v:.2f} s" for k, v in r["seconds"].items())
            print(f"{side} px photo -> relief + STL ({r['triangles']} triangles) + preview: {r['wall']:.2f} s "
                  f"(goal <= {goal} s, ratio {r['wall'] / goal:.2f}); {split}; peak memory {r['peak_mb']:.0f} MiB; "
                  f"SNet at {r['structure'][0]}x{r['structure'][1]}, DNet {'yes' if r['detail'] else 'no'}")
    if args.data.exists():
        q = mask_quality(args.data, args.photos)
        print(f"automatic masks on {q['photos']} rendered photos with 2-3 persons ({args.data}): mean IoU {q['iou']:.3f} "
              f"(worst {q['iou_min']:.3f}), every person found in {100 * q['all_found']:.0f}%, {q['seconds']:.2f} s per photo")


if __name__ == "__main__":
    main()

"""Benchmark of the automatic person masks: every person found, each outlined on its own.

Two photo sets with exact instance masks, both from a v2 shard folder (default
data/v2-256), every photo upscaled to 1024 pixels (the size a user's photo is searched at):

1. Rendered photos with 1-3 persons across all framings of the recipe: every 4th view of
   every scene, one of its lights in turn (at least 200 photos).
2. Crowded photos: 4-8 persons cut out of rendered photos with their instance masks,
   scaled, and pasted side by side and in front of one another onto a rendered photo's
   background (the persons it already shows stay; later ones hide earlier ones).

A true person counts when at least 0.05% of the photo shows it (a 40x13 pixel person at
1024 px). Figures per method: persons found (matched one to one to a predicted person with
IoU >= 0.5), mean instance IoU (over true persons, 0 for one not found), merged persons
(a predicted person covering 30% or more of two true ones), split persons (a true person
of whom two predicted persons each cover 20% or more), seconds per photo. Goals: 95% found
and mean IoU 0.90 on set 1, 85% found on set 2, at most 0.5 s per photo. The previous
method (IterativePoseSegmenter) runs beside the new one in the same run.

3. Held-out lights (``--heldout``, default data/v2-heldout): every view of other scenes
   rendered under the validation lights only, whose backgrounds (HDRIs) sets 1 and 2 do
   not show.

Sets 1 and 2 come from the first 80 shards. (A person network of our own, trained on the
later ones and scored here once, lost to the detectors alone: docs/training.md.)

    python benchmarks/masks.py [--data DIR] [--scenes 80] [--photos 240] [--crowded 60] [--seed 0]
                               [--heldout DIR]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from PIL import Image

from relief.persons import PersonSegmenter
from relief.shards import iter_samples, list_shards
from train.crowds import MIN_SHARE, composite, cutouts_and_backgrounds

from old_masks import IterativePoseSegmenter

ROOT = Path(__file__).resolve().parents[1]
SIDE = 1024


def rendered_set(shards: list[Path], count: int, every: int = 4) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """(rgb float32 (S, S, 3), instance ids (S, S) uint8, framing) for every ``every``-th view."""
    photos = []
    for shard in shards:
        for sample in iter_samples(shard):
            view = int(sample.meta.get("view", 0))
            if view % every:
                continue
            rgb = sample.photos[(view // every) % len(sample.photos)]
            framing = (sample.meta.get("camera") or {}).get("framing", "?")
            photos.append((_up(rgb), _up_ids(sample.mask), framing))
            if len(photos) >= count:
                return photos
    return photos


def crowded_set(shards: list[Path], count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Composites of 4-8 rendered persons (``train.crowds``)."""
    rng = np.random.default_rng(seed)
    cutouts, backgrounds = cutouts_and_backgrounds(shards)
    return [(*composite(backgrounds, cutouts, rng, SIDE), "crowd") for _ in range(count)]


def score(truth: np.ndarray, predicted: np.ndarray) -> dict:
    """Per-photo counts: true persons, found, IoU sum, merged, split."""
    true_ids = [k for k in np.unique(truth)[1:] if (truth == k).mean() >= MIN_SHARE]
    pred_ids = list(np.unique(predicted)[1:])
    iou = np.zeros((len(true_ids), len(pred_ids)))
    cover = np.zeros_like(iou)  # share of true person i covered by predicted j
    for i, t in enumerate(true_ids):
        true_mask = truth == t
        for j, p in enumerate(pred_ids):
            pred_mask = predicted == p
            inter = (true_mask & pred_mask).sum()
            if inter:
                iou[i, j] = inter / (true_mask | pred_mask).sum()
                cover[i, j] = inter / true_mask.sum()
    best = np.zeros(len(true_ids))
    used = set()
    for flat in np.argsort(-iou, axis=None):  # greedy one-to-one matching by IoU
        i, j = np.unravel_index(flat, iou.shape)
        if iou[i, j] <= 0:
            break
        if best[i] == 0 and j not in used:
            best[i] = iou[i, j]
            used.add(j)
    merged = sum(int((cover[:, j] >= 0.3).sum()) for j in range(len(pred_ids)) if (cover[:, j] >= 0.3).sum() >= 2)
    split = int(((cover >= 0.2).sum(axis=1) >= 2).sum())
    return {"persons": len(true_ids), "found": int((best >= 0.5).sum()), "iou": float(best.sum()),
            "merged": merged, "split": split}


def run(method, photos) -> dict:
    totals = {"persons": 0, "found": 0, "iou": 0.0, "merged": 0, "split": 0}
    seconds = []
    for rgb, truth, _ in photos:
        started = time.perf_counter()
        predicted = method.instances(rgb)
        seconds.append(time.perf_counter() - started)
        for key, value in score(truth, predicted).items():
            totals[key] += value
    persons = max(totals["persons"], 1)
    return {"photos": len(photos), "persons": totals["persons"], "found": totals["found"] / persons,
            "iou": totals["iou"] / persons, "merged": totals["merged"], "split": totals["split"],
            "seconds": float(np.median(seconds))}


def _up(rgb: np.ndarray) -> np.ndarray:
    image = Image.fromarray(rgb).resize((SIDE, SIDE), Image.Resampling.BICUBIC)
    return np.array(image, np.float32) / 255


def _up_ids(ids: np.ndarray) -> np.ndarray:
    return np.array(Image.fromarray(ids).resize((SIDE, SIDE), Image.Resampling.NEAREST))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "v2-256")
    parser.add_argument("--photos", type=int, default=240)
    parser.add_argument("--crowded", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenes", type=int, default=80,
                        help="use the first N shards only, so that a growing dataset gives the same photos")
    parser.add_argument("--heldout", type=Path, default=ROOT / "data" / "v2-heldout",
                        help="a shard folder of other scenes under the validation lights (every view is scored)")
    args = parser.parse_args()
    shards = list_shards(args.data)[:args.scenes]
    rendered = rendered_set(shards, args.photos)
    crowded = crowded_set(shards, args.crowded, args.seed)
    sets = [("rendered", rendered), ("crowded", crowded)]
    if args.heldout is not None and list_shards(args.heldout):
        heldout = rendered_set(list_shards(args.heldout), 1000, every=1)
        sets.append(("held-out lights", heldout))
        print(f"held-out set: {len(heldout)} photos of {args.heldout} (other scenes, validation lights only)")
    framings = {}
    for _, _, framing in rendered:
        framings[framing] = framings.get(framing, 0) + 1
    print(
        f"machine: {os.cpu_count()} cores; {len(rendered)} rendered photos from {len(shards)} shards of "
        f"{args.data} ({framings}), "
        f"{len(crowded)} crowded composites; all at {SIDE} px"
    )
    goals = {"rendered": "goal: found >= 95%, IoU >= 0.90", "crowded": "goal: found >= 85%",
             "held-out lights": "no goal: backgrounds sets 1 and 2 never show"}
    methods = [("new (detection first)", PersonSegmenter), ("old (iterative pose)", IterativePoseSegmenter)]
    for name, make in methods:
        method = make()
        for label, photos in sets:
            r = run(method, photos)
            print(f"{name}, {label}: {r['photos']} photos, {r['persons']} persons: found {100 * r['found']:.1f}%, "
                  f"mean instance IoU {r['iou']:.3f}, merged {r['merged']}, split {r['split']}, "
                  f"{r['seconds']:.2f} s per photo (goal <= 0.5 s, ratio {r['seconds'] / 0.5:.2f}); {goals[label]}")


if __name__ == "__main__":
    main()

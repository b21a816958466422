"""Training data of the person network: rendered photos with the detectors' persons.

For every chosen photo the detectors of :class:`relief.persons.PersonSegmenter` run as they
do in relief-predict, and their person probability and instance ids are stored beside the
photo and its exact instance mask, all at the network's side (256 px):

    python -m train.person_data --data data/v2-256 --first 80 --out data/person-net [--crowds 600] [--workers 2]

Shards before ``--first`` are left out (``benchmarks/masks.py`` scores on the first 80).
One ``.npz`` per shard and per chunk of crowded composites (``train.crowds``), written
atomically; a rerun skips finished files, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from PIL import Image

from relief.atomic import atomic_path
from relief.shards import iter_samples, list_shards
from train.crowds import composite, cutouts_and_backgrounds

SIDE = 256
CROWD_CHUNK = 50

_segmenter = None


def _detector():
    global _segmenter
    if _segmenter is None:
        from relief.persons import PersonSegmenter

        _segmenter = PersonSegmenter()  # the detectors alone: what the network refines
    return _segmenter


def priors(rgb: np.ndarray, side: int = SIDE) -> tuple[np.ndarray, np.ndarray]:
    """The detectors' person probability ``(side, side)`` uint8 (x255) and their instance
    ids ``(side, side)`` uint8 for a square photo ``rgb`` (float in [0, 1])."""
    labels, probability = _detector().detect(rgb)
    probability = Image.fromarray(probability.astype(np.float32)).resize((side, side), Image.Resampling.BOX)
    labels = Image.fromarray(labels).resize((side, side), Image.Resampling.NEAREST)
    return np.clip(np.rint(np.asarray(probability) * 255), 0, 255).astype(np.uint8), np.asarray(labels)


def _pack(path: Path, items: list[tuple[np.ndarray, np.ndarray]]) -> None:
    """``items``: (rgb float (S, S, 3), true ids (S, S)) -> one npz with the priors added."""
    rgb, truth, prior, prior_ids = [], [], [], []
    for photo, ids in items:
        probability, labels = priors(photo)
        rgb.append(np.clip(np.rint(photo * 255), 0, 255).astype(np.uint8))
        truth.append(ids.astype(np.uint8))
        prior.append(probability)
        prior_ids.append(labels)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, rgb=np.stack(rgb), truth=np.stack(truth), prior=np.stack(prior),
                                prior_ids=np.stack(prior_ids))


def _shard_task(task: tuple[Path, Path, int]) -> str:
    shard, path, photos_per_view = task
    items = []
    for sample in iter_samples(shard):
        view = int(sample.meta.get("view", 0))
        for k in range(min(photos_per_view, len(sample.photos))):
            photo = sample.photos[(view + k) % len(sample.photos)]
            items.append((photo.astype(np.float32) / 255, sample.mask))
    _pack(path, items)
    return path.name


def _crowd_task(task: tuple[list[Path], Path, int]) -> str:
    shards, path, seed = task
    cutouts, backgrounds = cutouts_and_backgrounds(shards)
    rng = np.random.default_rng(seed)
    _pack(path, [composite(backgrounds, cutouts, rng, SIDE) for _ in range(CROWD_CHUNK)])
    return path.name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/v2-256"))
    parser.add_argument("--first", type=int, default=80, help="the first shard used (earlier ones are scored on)")
    parser.add_argument("--last", type=int, default=None, help="one past the last shard used (default: all)")
    parser.add_argument("--out", type=Path, default=Path("data/person-net"))
    parser.add_argument("--photos-per-view", type=int, default=2)
    parser.add_argument("--crowds", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    shards = list_shards(args.data)[args.first:args.last]
    if not shards:
        raise SystemExit(f"{args.data}: no shards from number {args.first}; build them with `datagen build`")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "config.json").write_text(json.dumps({**vars(args), "data": str(args.data), "out": str(args.out),
                                                      "shards": [s.name for s in shards]}, indent=1))
    tasks = [(_shard_task, (s, args.out / f"{s.name.split('.')[0]}.npz", args.photos_per_view)) for s in shards]
    tasks += [(_crowd_task, (shards, args.out / f"crowd-{i:04d}.npz", args.seed * 1000 + i))
              for i in range(-(-args.crowds // CROWD_CHUNK))]
    todo = [(f, t) for f, t in tasks if not t[1].exists()]
    print(f"{len(tasks) - len(todo)} of {len(tasks)} files already done", flush=True)
    with get_context("spawn").Pool(args.workers) as pool:
        for name in pool.imap_unordered(_run, todo):
            print(name, flush=True)


def _run(job):
    function, task = job
    return function(task)


if __name__ == "__main__":
    main()

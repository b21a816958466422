"""Streaming training data from shards: worker processes, crops, flips, colour and exposure jitter.

Each data-loader worker of each process streams its own shards (the epoch's shard order is
a permutation drawn from (seed, epoch); worker g of G takes every G-th), verifies every
member against the shard index, mixes samples in a small shuffle buffer, and yields exactly
``items_per_worker`` items (cycling its shards if it runs short). Equal counts make the
data loader's round-robin over workers exact, so a resumed run skips precisely the batches
it had already used and continues with the same data order. All randomness of an item
comes from (seed, epoch, worker, item number).

A sample with a corrupt member is skipped with a warning naming the member; the count of
such skips travels with the batches (``batch["corrupt"]``) and is logged.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from relief.canvas_store import ShardCanvases
from relief.core import dome_height
from relief.core.resample import photo_to_float
from relief.predict import network_tensor
from relief.shards import decode_sample, iter_raw_samples, list_shards, missing_members, photo_splits, read_index
from train.augment import augment


@dataclass(frozen=True)
class Split:
    """Which shards and photos belong to the training or the validation split.

    Every ``val_every``-th shard (scene) is held out whole; of the other shards, photos
    under a validation light (the split ``datagen build`` recorded per photo) validate. With
    ``val_root`` (another dataset) every shard of ``root`` trains and ``val_root``'s validate.
    """

    train_shards: list[Path]
    val_shards: list[Path]
    separate: bool = False  # the validation shards are another dataset: no photo of a training shard validates

    @staticmethod
    def of(root: str | Path, val_every: int, val_root: str | Path | None = None) -> "Split":
        shards = list_shards(root)
        if not shards:
            raise ValueError(f"{root}: no shards found; build a dataset with `datagen build`")
        if val_root is not None:
            held = list_shards(val_root)
            if not held:
                raise ValueError(f"{val_root}: no shards found for validation; build them with `datagen build`")
            return Split(shards, held, separate=True)
        held = [s for i, s in enumerate(shards) if val_every and i % val_every == val_every - 1]
        return Split([s for s in shards if s not in held], held)

    @staticmethod
    def train_photos(meta: dict) -> list[int]:
        return [i for i, split in enumerate(photo_splits(meta)) if split != "validation"]

    @staticmethod
    def val_photos(meta: dict, held_out: bool) -> list[int]:
        splits = photo_splits(meta)
        return list(range(len(splits))) if held_out else [i for i, split in enumerate(splits) if split == "validation"]


def person_heights(shards: list[Path], limit: int = 400) -> dict:
    """How tall the persons are in the training views, for :func:`relief.predict.structure_side`.

    Returns ``{"resolution": the views' height in pixels, "p10", "p50", "p90": percentiles of
    the persons' height as a fraction of the frame's (the bounding box of the union mask)}``
    over up to ``limit`` views spread evenly over ``shards``.
    """
    from relief.predict import person_height_fraction
    from relief.shards import _decode_png

    total = sum(len(read_index(shard)["samples"]) for shard in shards)
    step = max(1, total // limit)
    fractions, rows, number = [], 0, 0
    for shard in shards:
        for _, members in iter_raw_samples(shard):
            number += 1
            if (number - 1) % step or "mask.png" not in members:
                continue
            mask = _decode_png(members["mask.png"]) > 0
            fraction = person_height_fraction(mask)
            if fraction is not None:
                rows = mask.shape[0]
                fractions.append(fraction)
    if not fractions:
        raise ValueError(f"no person masks in {[str(s) for s in shards]}")
    p10, p50, p90 = np.percentile(fractions, [10, 50, 90])
    return {"resolution": int(rows), "p10": round(float(p10), 4), "p50": round(float(p50), 4),
            "p90": round(float(p90), 4), "views": len(fractions)}


def count_samples(shards: list[Path]) -> int:
    return sum(len(read_index(s)["samples"]) for s in shards)


def make_item(members: dict[str, bytes], key: str, photo: int, *, crop: int, rng: np.random.Generator | None,
              augmentation: str = "camera", canvas: np.ndarray | None = None) -> dict:
    """Decode one sample and build a training item for one of its photos.

    Returns:
        ``input`` (4, C, C) float32 (masked photo in [0, 1] and mask), ``dome`` (1, C, C) the
        mask's dome (of the whole view, then cropped: what a prior network sees at prediction),
        augmented by :func:`train.augment.augment` (``augmentation``: its style) in training,
        ``height`` (1, C, C) target in pixel units, ``mask`` (1, C, C) float32, and with
        ``canvas`` (``(4, H, W)`` of the whole view, :func:`relief.canvas_store.photo_canvas`) its crop ``canvas``
        (4, C, C), flipped with the photo. ``rng`` None: centre crop, no flip, no jitter
        (validation).
    """
    sample = decode_sample(key, members)
    mask = (sample.mask > 0).astype(np.float32)
    height = sample.height_target()
    dome = dome_height(mask > 0).astype(np.float32)
    image = photo_to_float(sample.photos[photo])
    rows, cols = mask.shape
    size = min(crop, rows, cols)
    if rng is None:
        top, left = (rows - size) // 2, (cols - size) // 2
    else:
        top, left = int(rng.integers(0, rows - size + 1)), int(rng.integers(0, cols - size + 1))
    window = (slice(top, top + size), slice(left, left + size))
    image, mask, height, dome = image[window], mask[window], height[window], dome[window]
    canvas = canvas[(slice(None),) + window] if canvas is not None else None
    if rng is not None:
        if rng.random() < 0.5:
            image, mask, height, dome = image[:, ::-1], mask[:, ::-1], height[:, ::-1], dome[:, ::-1]
            canvas = canvas[:, :, ::-1] if canvas is not None else None
        image = augment(image, rng, style=augmentation)
    # The network input exactly as prediction builds it (relief.predict.network_tensor).
    item = {
        "input": network_tensor(image, mask)[0],
        "dome": torch.from_numpy(np.ascontiguousarray(dome)[None]),
        "height": torch.from_numpy(np.ascontiguousarray(height)[None]),
        "mask": torch.from_numpy(np.ascontiguousarray(mask)[None]),
    }
    if canvas is not None:
        item["canvas"] = torch.from_numpy(np.ascontiguousarray(canvas, dtype=np.float32))
    return item


class CorruptCounter:
    """Counts skipped corrupt samples (each warned about once) until the next :meth:`take`."""

    def __init__(self):
        self.count = 0

    def warn(self, message: str) -> None:
        self.count += 1
        print(f"warning: {message}", file=sys.stderr)

    def take(self) -> int:
        count, self.count = self.count, 0
        return count


class TrainStream(IterableDataset):
    """The training items of one process; call :meth:`set_epoch` before each epoch."""

    def __init__(self, split: Split, *, crop: int, batch_size: int, seed: int, workers: int,
                 rank: int = 0, world: int = 1, shuffle_buffer: int = 32, augmentation: str = "camera",
                 canvases: bool = False):
        self.split, self.crop, self.batch_size, self.seed = split, crop, batch_size, seed
        self.canvases = canvases
        self.augmentation = augmentation
        self.workers, self.rank, self.world, self.shuffle_buffer = max(workers, 1), rank, world, shuffle_buffer
        total = count_samples(split.train_shards)
        per_worker = total // (self.workers * world)
        self.items_per_worker = per_worker - per_worker % batch_size
        if self.items_per_worker == 0:
            raise ValueError(f"{total} training samples are too few for {world} process(es) x {self.workers} worker(s) "
                             f"x batch {batch_size}; use fewer workers or a smaller batch")
        self.epoch, self.skip_batches = 0, 0

    @property
    def batches_per_epoch(self) -> int:
        return self.workers * self.items_per_worker // self.batch_size

    def set_epoch(self, epoch: int, skip_batches: int = 0) -> None:
        """Select the epoch, and how many of its first batches (of this process) to skip."""
        self.epoch, self.skip_batches = epoch, skip_batches

    def __iter__(self):
        info = get_worker_info()
        workers = info.num_workers if info else 1
        if workers != self.workers:
            raise RuntimeError(f"TrainStream was sized for {self.workers} workers but runs with {workers}")
        # The loader takes its first batch from worker 0, the next from worker 1 and so on,
        # whatever was skipped: worker 0 of a loader resumed after k batches plays the part of
        # worker k % workers of the epoch's first loader (else an odd k swaps the batches in
        # pairs, with 2 workers, and the resumed run leaves the uninterrupted one).
        worker = ((info.id if info else 0) + self.skip_batches) % workers
        g, total = self.rank * workers + worker, self.world * workers
        order = np.random.default_rng([self.seed, self.epoch]).permutation(len(self.split.train_shards))
        mine = [self.split.train_shards[i] for i in order[g::total]] or [self.split.train_shards[order[g % len(order)]]]
        # The loader takes batch b from worker b % workers, so this worker's share of the
        # skipped batches is the count of b < skip_batches with b % workers == worker.
        skipped = max(0, -(-(self.skip_batches - worker) // workers)) * self.batch_size
        corrupt = CorruptCounter()
        stream = self._shuffled(mine, np.random.default_rng([self.seed, self.epoch, g, 1]), corrupt.warn)
        canvases = ShardCanvases() if self.canvases else None
        for number in range(self.items_per_worker):
            shard, key, members, photos = next(stream)
            if number < skipped:
                continue
            rng = np.random.default_rng([self.seed, self.epoch, g, 2, number])
            photo = photos[int(rng.integers(len(photos)))]
            item = make_item(members, key, photo, crop=self.crop, rng=rng, augmentation=self.augmentation,
                             canvas=canvases.photo(shard, key, photo) if canvases else None)
            item["corrupt"] = torch.tensor(corrupt.take())
            yield item

    def _shuffled(self, shards: list[Path], rng: np.random.Generator, warn):
        """Raw training samples of ``shards``, cycling, through a shuffle buffer."""
        buffer = []
        while True:
            found = False
            for shard in shards:
                for key, members in iter_raw_samples(shard, verify=True, on_error=warn):
                    lost = missing_members(members)
                    if lost:
                        warn(f"{shard}: sample {key} lacks {', '.join(lost)} (a damaged tar header?); skipped")
                        continue
                    photos = self.split.train_photos(json.loads(members["json"]))
                    if not photos:
                        continue
                    found = True
                    buffer.append((shard, key, members, photos))
                    if len(buffer) >= self.shuffle_buffer:
                        yield buffer.pop(int(rng.integers(len(buffer))))
            if not found and not buffer:
                raise RuntimeError(f"no usable training sample in {[str(s) for s in shards]}")
            while buffer and len(buffer) > self.shuffle_buffer // 2:
                yield buffer.pop(int(rng.integers(len(buffer))))


def validation_items(split: Split, *, crop: int, limit: int | None = None, warn=None, canvases: bool = False):
    """Every validation item once, in a fixed order: held-out scenes, and validation lights
    (with their canvases when ``canvases``)."""
    count = 0
    store = ShardCanvases() if canvases else None
    held = set(split.val_shards)
    for shard in split.val_shards + ([] if split.separate else split.train_shards):
        report = warn or (lambda m: print(f"warning: {m}", file=sys.stderr))
        for key, members in iter_raw_samples(shard, verify=True, on_error=report):
            if missing_members(members):
                report(f"{shard}: sample {key} lacks {', '.join(missing_members(members))}; skipped")
                continue
            for photo in split.val_photos(json.loads(members["json"]), shard in held):
                yield make_item(members, key, photo, crop=crop, rng=None,
                                canvas=store.photo(shard, key, photo) if store else None)
                count += 1
                if limit is not None and count >= limit:
                    return

"""Benchmark of the trainer: network inference and training-step times, data-loader throughput.

- SNet and DNet inference on one input of 512x512 and 1024x1024 (eval mode, no grad),
  median of 5 after a warm-up. Goal: SNet at 1024x1024 in at most 1.0 s.
- One SNet training step (forward, L2s loss, backward, Adam) on a batch of 8 crops of
  256x256, median of 5. Goal: at most 1.5 s.
- The streaming data loader (2 workers: decode, verify, crop, flip, jitter, targets) in
  samples per second on a shard folder (DATA, or synthetic 256x256 shards made here),
  against the rate one training step consumes: the ratio must exceed 1 for the loader not
  to be the bottleneck.

    python benchmarks/train_step.py [--data DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from relief.networks import build_network
from train.data import Split, TrainStream
from train.losses import LossParams, loss_l2


def median_time(fn, repeats=5) -> float:
    fn()
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        fn()
        times.append(time.perf_counter() - started)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", help="shard folder (default: synthetic shards made in a temporary folder)")
    args = parser.parse_args()
    torch.manual_seed(0)
    print(f"machine: {os.cpu_count()} cores, torch {torch.__version__}, {torch.get_num_threads()} threads")
    for name in ("snet", "dnet"):
        net = build_network(name).eval()
        params = sum(p.numel() for p in net.parameters())
        for size in (512, 1024):
            x = torch.rand(1, 4, size, size)
            with torch.no_grad():
                seconds = median_time(lambda: net(x))
            goal = "  (goal <= 1.0 s, ratio {:.2f})".format(seconds / 1.0) if name == "snet" and size == 1024 else ""
            print(f"{name} ({params / 1e6:.2f} M parameters) inference {size}x{size}: {seconds:.3f} s{goal}")

    net = build_network("snet").train()
    optimizer = torch.optim.Adam(net.parameters(), lr=2e-4)
    x = torch.rand(8, 4, 256, 256)
    height = torch.rand(8, 1, 256, 256) * 40
    mask = (torch.rand(8, 1, 256, 256) > 0.4).float()

    def step():
        loss = loss_l2(net(x), height, mask, LossParams())
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step_seconds = median_time(step)
    print(
        f"snet training step, batch 8 x 256x256: {step_seconds:.3f} s  (goal <= 1.5 s, ratio {step_seconds / 1.5:.2f})"
    )

    with tempfile.TemporaryDirectory() as tmp:
        data = args.data
        if data is None:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from synthetic_shards import make_training_shards

            data = make_training_shards(Path(tmp), scenes=8, views=20, size=256)
        split = Split.of(data, 10 if args.data else 0)
        stream = TrainStream(split, crop=256, batch_size=8, seed=0, workers=2)
        # Whole epochs, so that worker start-up counts as it does in training.
        started, count, epoch = time.perf_counter(), 0, 0
        while count < 400:
            stream.set_epoch(epoch)
            for batch in DataLoader(stream, batch_size=8, num_workers=2):
                count += len(batch["input"])
            epoch += 1
        rate = count / (time.perf_counter() - started)
        needed = 8 / step_seconds
        print(f"data loader (2 workers, {data}): {rate:.1f} samples/s; one training step consumes {needed:.1f} "
              f"samples/s; ratio {rate / needed:.2f}")


if __name__ == "__main__":
    main()

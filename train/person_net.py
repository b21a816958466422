"""Train the person network (relief.person_net) on the detectors' persons of rendered photos.

    python -m train.person_net --data data/person-net --out runs/person-net [--steps 3000]

``--data`` is what ``python -m train.person_data`` wrote. Every 10th shard file validates.
Each step draws its batch and augmentations from (seed, step), and a checkpoint (weights,
optimizer, step) is written every ``--checkpoint-every`` steps, so an interrupted run
resumes where its last checkpoint left it and sees the same batches as an uninterrupted
one. The model goes to ``OUT/person-net.safetensors`` with its JSON record (config,
data, validation losses); the config is saved as ``OUT/config.json`` at the start.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.nn import functional as F

from relief.person_net import CENTRE_SIGMA, OFFSET_UNIT, WIDTHS, PersonNet, network_input, save
from train.checkpoint import load_checkpoint, save_checkpoint

SIDE = 256


@dataclass(frozen=True)
class PersonNetConfig:
    data: str
    out: str
    steps: int = 3000
    batch: int = 8
    lr: float = 2e-3
    seed: int = 0
    val_every: int = 10
    checkpoint_every: int = 250
    centre_weight: float = 200.0  # Panoptic-DeepLab's weights: heat maps are small numbers
    offset_weight: float = 1.0
    prior_drop: float = 0.1  # share of items with no detector input at all
    person_drop: float = 0.2  # chance that each detector person is left out (a detector miss)
    threads: int = 2


def load_arrays(files: list[Path]) -> dict[str, np.ndarray]:
    parts = [np.load(f) for f in files]
    return {key: np.concatenate([p[key] for p in parts]) for key in ("rgb", "truth", "prior", "prior_ids")}


def targets(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(H, W)`` true ids -> person ``(H, W)``, centre heat ``(H, W)``, offsets ``(2, H, W)``
    (x, y to the person's centre of mass, pixels / ``OFFSET_UNIT``), all float32."""
    rows, cols = np.mgrid[:ids.shape[0], :ids.shape[1]].astype(np.float32)
    heat = np.zeros(ids.shape, np.float32)
    offset = np.zeros((2, *ids.shape), np.float32)
    for k in np.unique(ids)[1:]:
        inside = ids == k
        cy, cx = rows[inside].mean(), cols[inside].mean()
        heat = np.maximum(heat, np.exp(-((rows - cy) ** 2 + (cols - cx) ** 2) / (2 * CENTRE_SIGMA ** 2)))
        offset[0][inside] = (cx - cols[inside]) / OFFSET_UNIT
        offset[1][inside] = (cy - rows[inside]) / OFFSET_UNIT
    return (ids > 0).astype(np.float32), heat, offset


def augment(item: tuple[np.ndarray, ...], rng: np.random.Generator, config: PersonNetConfig) -> tuple[np.ndarray, ...]:
    """Zoom and crop, mirror, colour and exposure, detector misses: ``(rgb, truth, prior, prior_ids)``."""
    rgb, truth, prior, prior_ids = item
    if rng.random() < 0.5:
        side = int(SIDE * rng.uniform(1.0, 1.6))
        top, left = rng.integers(0, side - SIDE + 1, size=2)
        crop = (slice(top, top + SIDE), slice(left, left + SIDE))
        rgb = cv2.resize(rgb, (side, side), interpolation=cv2.INTER_LINEAR)[crop]
        prior = cv2.resize(prior, (side, side), interpolation=cv2.INTER_LINEAR)[crop]
        truth = cv2.resize(truth, (side, side), interpolation=cv2.INTER_NEAREST)[crop]
        prior_ids = cv2.resize(prior_ids, (side, side), interpolation=cv2.INTER_NEAREST)[crop]
    if rng.random() < 0.5:
        rgb, truth, prior, prior_ids = (a[:, ::-1] for a in (rgb, truth, prior, prior_ids))
    photo = rgb.astype(np.float32) / 255
    photo = photo ** rng.uniform(0.7, 1.4) * rng.uniform(0.7, 1.3) * rng.uniform(0.9, 1.1, size=3)
    grey = photo.mean(axis=2, keepdims=True)
    photo = grey + (photo - grey) * rng.uniform(0.5, 1.3)
    rgb = np.clip(np.rint(photo * 255), 0, 255).astype(np.uint8)
    prior, prior_ids = prior.copy(), prior_ids.copy()
    if rng.random() < config.prior_drop:
        prior[:], prior_ids[:] = 0, 0
    else:
        for k in np.unique(prior_ids)[1:]:
            if rng.random() < config.person_drop:
                gone = prior_ids == k
                prior[gone], prior_ids[gone] = 0, 0
    return rgb, truth, prior, prior_ids


def batch_tensors(items: list[tuple[np.ndarray, ...]]) -> tuple[torch.Tensor, ...]:
    rgb, truth, prior, prior_ids = (np.stack(a) for a in zip(*items))
    made = [targets(ids) for ids in truth]
    person, heat, offset = (torch.from_numpy(np.stack(a)) for a in zip(*made))
    return network_input(rgb, prior, prior_ids), person, heat, offset


def losses(output: torch.Tensor, person, heat, offset, config: PersonNetConfig) -> dict[str, torch.Tensor]:
    person_loss = F.binary_cross_entropy_with_logits(output[:, 0], person)
    centre_loss = F.mse_loss(torch.sigmoid(output[:, 1]), heat)
    inside = person[:, None]
    offset_loss = (torch.abs(output[:, 2:] - offset) * inside).sum() / inside.sum().clamp(min=1) / 2
    total = person_loss + config.centre_weight * centre_loss + config.offset_weight * offset_loss
    return {"total": total, "person": person_loss, "centre": centre_loss, "offset": offset_loss}


def validate(network: PersonNet, arrays: dict[str, np.ndarray], config: PersonNetConfig) -> dict[str, float]:
    network.eval()
    sums: dict[str, float] = {}
    with torch.no_grad():
        for start in range(0, len(arrays["rgb"]), 16):
            items = list(zip(*(arrays[k][start:start + 16] for k in ("rgb", "truth", "prior", "prior_ids"))))
            x, person, heat, offset = batch_tensors(items)
            for name, value in losses(network(x), person, heat, offset, config).items():
                sums[name] = sums.get(name, 0.0) + float(value) * len(items)
    network.train()
    return {name: value / len(arrays["rgb"]) for name, value in sums.items()}


def train(config: PersonNetConfig, *, stop_at: int | None = None) -> Path | None:
    """Train (or resume) a run; returns the exported model, or None when ``stop_at`` (a step
    count, for tests of resuming) ended it early after that step's checkpoint. Torch's
    thread count is the config's during the run and restored after it."""
    threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        return _train(config, stop_at)
    finally:
        torch.set_num_threads(threads)


def _train(config: PersonNetConfig, stop_at: int | None) -> Path | None:
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(asdict(config), indent=1))
    files = sorted(Path(config.data).glob("*.npz"))
    if not files:
        raise SystemExit(f"{config.data}: no .npz files; make them with `python -m train.person_data`")
    val_files = files[config.val_every - 1::config.val_every]
    train_arrays = load_arrays([f for f in files if f not in val_files])
    val_arrays = load_arrays(val_files)
    print(f"{len(train_arrays['rgb'])} training and {len(val_arrays['rgb'])} validation photos", flush=True)
    torch.manual_seed(config.seed)
    network = PersonNet(WIDTHS)
    optimizer = torch.optim.AdamW(network.parameters(), lr=config.lr, weight_decay=1e-4)
    checkpoint = out / "checkpoint.safetensors"
    step = 0
    if checkpoint.exists():
        step = load_checkpoint(checkpoint, network, optimizer)["step"]
        print(f"resumed at step {step}", flush=True)
    network.train()
    log = out / "train-log.jsonl"
    started = time.perf_counter()
    while step < config.steps:
        rng = np.random.default_rng((config.seed, step))
        picks = rng.integers(len(train_arrays["rgb"]), size=config.batch)
        items = [augment(tuple(train_arrays[k][i] for k in ("rgb", "truth", "prior", "prior_ids")), rng, config)
                 for i in picks]
        for group in optimizer.param_groups:  # cosine decay, drawn from the step alone (resumable)
            group["lr"] = config.lr * 0.5 * (1 + np.cos(np.pi * step / config.steps))
        x, person, heat, offset = batch_tensors(items)
        parts = losses(network(x), person, heat, offset, config)
        optimizer.zero_grad()
        parts["total"].backward()
        optimizer.step()
        step += 1
        if step % 50 == 0:
            record = {"step": step, **{k: round(float(v.detach()), 5) for k, v in parts.items()},
                      "seconds": round(time.perf_counter() - started, 1)}
            if step % config.checkpoint_every == 0 or step == config.steps:
                record["val"] = {k: round(v, 5) for k, v in validate(network, val_arrays, config).items()}
                save_checkpoint(checkpoint, network, optimizer, {"step": step})
            with open(log, "a") as handle:
                handle.write(json.dumps(record) + "\n")
            print(json.dumps(record), flush=True)
        if stop_at is not None and step >= stop_at:
            return None
    final = validate(network, val_arrays, config)
    data_config = Path(config.data) / "config.json"
    info = {"config": asdict(config), "validation": final, "train_photos": int(len(train_arrays["rgb"])),
            "data": json.loads(data_config.read_text()) if data_config.exists() else None}
    save(out / "person-net", network, info)
    return out / "person-net.safetensors"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/person-net")
    parser.add_argument("--out", default="runs/person-net")
    parser.add_argument("--steps", type=int, default=PersonNetConfig.steps)
    parser.add_argument("--batch", type=int, default=PersonNetConfig.batch)
    parser.add_argument("--lr", type=float, default=PersonNetConfig.lr)
    parser.add_argument("--seed", type=int, default=PersonNetConfig.seed)
    args = parser.parse_args()
    print(train(PersonNetConfig(**vars(args))))


if __name__ == "__main__":
    main()

"""The training loop of ``relief-train``: stages, validation, early stopping, resume, DDP.

Run folder layout::

    RUN/config.json                    the TrainConfig
    RUN/checkpoints/<stage>/last.safetensors   model + optimizer + state (resume point)
    RUN/checkpoints/<stage>/best.safetensors   best validation weights so far
    RUN/models/<stage>.safetensors + .json     the exported model of a finished stage
    RUN/tensorboard/                   scalars and images
    RUN/train-log.jsonl                the logged losses, one JSON line each

Under ``torchrun --nproc-per-node N`` each process reads its own part of the shards and
DistributedDataParallel averages gradients (gloo on CPU, nccl on GPUs); rank 0 writes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from relief import __version__
from relief import torch_ops as T
from relief.atomic import sha256_of, write_bytes_atomic
from relief.core import shade
from relief.model import save_model
from relief.networks import build_network, needs_canvas, needs_dome
from train.checkpoint import load_checkpoint, save_checkpoint
from train.config import Stage, TrainConfig
from train.data import Split, TrainStream, person_heights, validation_items
from train.losses import LOSSES, structure_target
from train.schedule import learning_rate

VALIDATION_LIMIT = 512  # validation items per evaluation


class ConfigMismatch(ValueError):
    """A resumed run whose configuration differs from the one it was started with."""


@dataclass
class StageState:
    """Where a stage stands; saved in every checkpoint and restored on resume."""

    epoch: int = 0
    step_in_epoch: int = 0
    step: int = 0
    best: float = math.inf
    bad_epochs: int = 0
    corrupt: int = 0


class StepBudget:
    """At most ``steps`` optimizer steps in this call (None: no limit)."""

    def __init__(self, steps: int | None):
        self.left = steps

    @property
    def spent(self) -> bool:
        return self.left is not None and self.left <= 0

    def take(self) -> None:
        if self.left is not None:
            self.left -= 1


@dataclass
class Run:
    """What every stage of one call shares."""

    config: TrainConfig
    run_dir: Path
    split: Split
    data_id: dict
    rank: int
    world: int
    device: str
    progress: bool
    writer: object | None
    person_heights: dict | None = None  # of the training views, measured at the first export
    started_from: dict | None = None  # the init model, read when the run (or this call) started


@dataclass
class StageRun:
    """One stage being trained: its networks, optimizer, checkpoint folder and state."""

    index: int
    stage: Stage
    model: torch.nn.Module
    network: torch.nn.Module  # the model, wrapped in DDP when there are several processes
    optimizer: torch.optim.Optimizer
    folder: Path
    state: StageState


def train(config: TrainConfig, run_dir: str | Path, *, resume: bool = False, device: str = "cpu",
          progress: bool = True, max_steps: int | None = None) -> dict:
    """Run (or resume) every stage of ``config``; returns ``{stage: validation loss}``.

    ``max_steps`` stops after that many optimizer steps in this call (for tests and
    benchmarks); a later ``resume=True`` call continues exactly where it stopped.
    """
    run_dir = Path(run_dir)
    started_from = None
    if config.init_model:
        # Hashed at the start, so that the model records the weights it started from (a file
        # replaced later changes the hash, and a resumed run refuses it as other settings).
        started_from = _started_from(config.init_model)
        config = replace(config, init_model_sha256=started_from["weights_sha256"])
    rank, world = _init_distributed(device)
    if rank == 0:
        _claim_run(run_dir, config, resume)
    if world > 1:
        torch.distributed.barrier()
    split = Split.of(config.data, config.val_every, config.val_data)
    run = Run(config, run_dir, split, _data_identity(config.data, split), rank, world, device, progress,
              _tensorboard(run_dir, rank), started_from=started_from)
    budget = StepBudget(max_steps)
    results = {}
    for index, stage in enumerate(config.stages):
        exported = run_dir / "models" / f"{stage.name}.json"
        if exported.exists():
            results[stage.name] = json.loads(exported.read_text())["validation"]["loss"]
            continue
        current = _resume(run, index, stage)
        finished = _train_stage(run, current, budget)
        if not finished:  # the step budget ran out
            break
        _export(run, current)
        results[stage.name] = current.state.best
    if run.writer is not None:
        run.writer.close()
    return results


def _resume(run: Run, index: int, stage: Stage) -> StageRun:
    """The stage's model and optimizer: fresh (or from ``init_from``), or from its last checkpoint."""
    torch.manual_seed(run.config.seed * 1000 + index)
    model = build_network(stage.network).to(run.device)
    if stage.init_from:
        load_checkpoint(run.run_dir / "checkpoints" / stage.init_from / "best.safetensors", model, None)
    elif run.config.init_model and stage.name == _first_snet(run.config):
        model = start_from(run.config.init_model, stage.network, run.config.init_model_sha256).to(run.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=run.config.lr)
    folder = run.run_dir / "checkpoints" / stage.name
    state = StageState()
    if (folder / "last.safetensors").exists():
        saved = load_checkpoint(folder / "last.safetensors", model, optimizer)
        _check_same(saved["config"], run.config.as_dict(), folder)
        state = StageState(**saved["progress"])
    network = torch.nn.parallel.DistributedDataParallel(model) if run.world > 1 else model
    return StageRun(index, stage, model, network, optimizer, folder, state)


def _first_snet(config: TrainConfig) -> str | None:
    """The SNet stage ``config.init_model`` starts: the first that starts from no earlier stage."""
    return next((s.name for s in config.stages if s.loss != "detail" and not s.init_from), None)


def start_from(model_file: str | Path, variant: str, sha256: str | None = None) -> torch.nn.Module:
    """A ``variant`` network holding a model file's weights: the same network, or a dome
    network widened to the canvas variant of it; ValueError when they do not fit, or when
    the weights' SHA-256 is not ``sha256`` (the file the run started from, replaced since)."""
    from relief.model import ModelError, load_model, model_files
    from relief.networks import VARIANTS, widen_to_canvas

    if sha256 is not None:
        try:
            now = sha256_of(model_files(model_file)[0])
        except (ModelError, OSError) as error:
            raise ValueError(f"--init-model: {error}") from None
        if now != sha256:
            raise ValueError(f"--init-model {model_file}: its weights changed since the run started (SHA-256 "
                             f"{now[:12]}..., not {sha256[:12]}...); put the file back or start a new run")
    try:
        network, info = load_model(model_file)
    except ModelError as error:
        raise ValueError(f"--init-model: {error}") from None
    try:
        if VARIANTS[variant].get("canvas") and not info.get("network", {}).get("canvas"):
            return widen_to_canvas(network.state_dict(), variant)
        wanted = build_network(variant)
        wanted.load_state_dict(network.state_dict())
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"--init-model {model_file}: its network ({info.get('network', {}).get('variant')}) does not "
                         f"fit --snet {variant} ({str(error).splitlines()[0]}); give a model of the same variant or "
                         "its dome variant") from None
    return wanted


def _train_stage(run: Run, current: StageRun, budget: StepBudget) -> bool:
    """Epochs until the stage's count or early stopping; False when the step budget ran out first."""
    config, state = run.config, current.state
    stream = TrainStream(run.split, crop=config.crop, batch_size=config.batch_size, seed=config.seed + current.index,
                         workers=config.workers, rank=run.rank, world=run.world, shuffle_buffer=config.shuffle_buffer,
                         augmentation=config.augmentation, canvases=needs_canvas(current.model))
    while state.epoch < current.stage.epochs and state.bad_epochs < config.patience:
        if not _train_epoch(run, current, stream, budget):
            _checkpoint(run, current)
            return False
        _end_epoch(run, current)
    return True


def _train_epoch(run: Run, current: StageRun, stream: TrainStream, budget: StepBudget) -> bool:
    """The rest of the current epoch (from ``step_in_epoch``); False when the budget ran out."""
    from tqdm import tqdm

    config, state, stage = run.config, current.state, current.stage
    stream.set_epoch(state.epoch, skip_batches=state.step_in_epoch)
    loader = DataLoader(stream, batch_size=config.batch_size, num_workers=config.workers)
    bar = tqdm(total=stream.batches_per_epoch, initial=state.step_in_epoch, disable=not run.progress or run.rank != 0,
               desc=f"{stage.name} epoch {state.epoch + 1}/{stage.epochs}", file=sys.stderr, unit="step")
    current.model.train()
    loss_fn = LOSSES[stage.loss]
    tick = time.perf_counter()
    try:
        for batch in loader:
            if budget.spent:
                return False
            inputs, height, mask = (batch[k].to(run.device) for k in ("input", "height", "mask"))
            inputs = with_prior(current.model, inputs, batch["dome"].to(run.device),
                                batch["canvas"].to(run.device) if "canvas" in batch else None)
            loss = loss_fn(current.network(inputs), height, mask, config.loss)
            rate = learning_rate(config.lr, config.lr_schedule, state.step, stage.epochs * stream.batches_per_epoch)
            for group in current.optimizer.param_groups:
                group["lr"] = rate
            current.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            current.optimizer.step()
            state.step += 1
            state.step_in_epoch += 1
            state.corrupt += int(batch["corrupt"].sum())
            budget.take()
            bar.update(1)
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if state.step % config.log_every == 0:
                _log_step(run, current, loss.item(), time.perf_counter() - tick, (inputs, height, mask))
                tick = time.perf_counter()
            if state.step % config.checkpoint_every == 0:
                _checkpoint(run, current)
    finally:
        bar.close()
    return True


def _end_epoch(run: Run, current: StageRun) -> None:
    """Validate, keep the best weights, count epochs without gain, checkpoint."""
    state = current.state
    val = validate(current.model, current.stage, run.split, run.config, run.device)
    state.epoch += 1
    state.step_in_epoch = 0
    if run.writer is not None:
        run.writer.add_scalar(f"{current.stage.name}/validation_loss", val, state.step)
        _append_log(
            run, {"stage": current.stage.name, "step": state.step, "epoch": state.epoch, "validation_loss": val}
        )
    if val < state.best:
        state.best, state.bad_epochs = val, 0
        if run.rank == 0:
            save_checkpoint(current.folder / "best.safetensors", current.model, current.optimizer,
                            {"validation": val, "epoch": state.epoch})
    else:
        state.bad_epochs += 1
    _checkpoint(run, current)


def _checkpoint(run: Run, current: StageRun) -> None:
    if run.rank == 0:
        save_checkpoint(
            current.folder / "last.safetensors",
            current.model,
            current.optimizer,
            {"config": run.config.as_dict(), "stage": current.stage.name, "progress": asdict(current.state)},
        )


def _log_step(run: Run, current: StageRun, loss: float, seconds: float, batch) -> None:
    """One line in ``train-log.jsonl`` and the TensorBoard scalars; images every tenth time."""
    if run.writer is None:
        return
    config, state, name = run.config, current.state, current.stage.name
    _append_log(run, {"stage": name, "step": state.step, "epoch": state.epoch, "loss": loss, "corrupt": state.corrupt,
                      "lr": current.optimizer.param_groups[0]["lr"]})
    writer = run.writer
    writer.add_scalar(f"{name}/loss_{current.stage.loss}", loss, state.step)
    writer.add_scalar(f"{name}/lr", current.optimizer.param_groups[0]["lr"], state.step)
    writer.add_scalar(
        f"{name}/samples_per_second", config.batch_size * run.world * config.log_every / seconds, state.step
    )
    writer.add_scalar(f"{name}/corrupt_samples_skipped", state.corrupt, state.step)
    if state.step % (config.log_every * 10) == 0:
        _log_images(writer, current.stage, *batch, current.network, config, state.step)


def _append_log(run: Run, entry: dict) -> None:
    """One line of ``train-log.jsonl``: a logged step (``loss``) or an epoch's ``validation_loss``."""
    with open(run.run_dir / "train-log.jsonl", "a") as log:
        log.write(json.dumps(entry) + "\n")


def _export(run: Run, current: StageRun) -> None:
    """Write the stage's best weights as a model file (rank 0), then wait for every process."""
    stage, state, config = current.stage, current.state, run.config
    if run.rank == 0:
        load_checkpoint(current.folder / "best.safetensors", current.model, None)
        if run.person_heights is None:
            run.person_heights = person_heights(run.split.train_shards)
        heights = run.person_heights
        info = {
            "stage": stage.name,
            "style": stage.style,
            "loss": stage.loss,
            "loss_params": asdict(config.loss),
            "input": "masked photo RGB in [0, 1] + mask" + (" + its dome" if needs_dome(current.model) else "")
                     + (" + face and body canvases (relief-canvas)" if needs_canvas(current.model) else ""),
            "output": "height in pixel units" if stage.loss != "detail" else "detail Laplacian in pixel units",
            "trained_resolution": heights["resolution"],
            "crop": config.crop,
            "person_height_fraction": heights,
            "training_data": run.data_id,
            **({"started_from": run.started_from}
               if run.started_from and stage.name == _first_snet(config) else {}),
            "validation": {"loss": state.best, "epochs": state.epoch, "corrupt_samples_skipped": state.corrupt},
            "train_config": config.as_dict(),
            "photo2relief": __version__,
            "torch": torch.__version__,
        }
        save_model(run.run_dir / "models" / stage.name, current.model, stage.network, info)
    if run.world > 1:
        torch.distributed.barrier()


def _started_from(model_file: str) -> dict:
    """What a stage started from: the model file, its weights' SHA-256, stage and training data."""
    from relief.model import model_files, read_model_info

    info = read_model_info(model_file)
    return {"model": str(model_file), "weights_sha256": sha256_of(model_files(model_file)[0]),
            "stage": info.get("stage"), "variant": info.get("network", {}).get("variant"),
            "training_data": info.get("training_data"), "started_from": info.get("started_from")}


def with_prior(model, inputs: torch.Tensor, dome: torch.Tensor, canvas: torch.Tensor | None = None) -> torch.Tensor:
    """The network's input: the 4 channels, the dome when ``model`` takes it, and the
    canvases when it takes those."""
    if needs_canvas(model):
        return torch.cat([inputs, dome, canvas], dim=1)
    return torch.cat([inputs, dome], dim=1) if needs_dome(model) else inputs


@torch.no_grad()
def validate(model, stage: Stage, split: Split, config: TrainConfig, device: str) -> float:
    """Mean loss of ``stage`` over the validation items (a fixed set, the same every time)."""
    model.eval()
    total, count = 0.0, 0
    for item in validation_items(split, crop=config.crop, limit=VALIDATION_LIMIT, canvases=needs_canvas(model)):
        inputs, height, mask = (item[k][None].to(device) for k in ("input", "height", "mask"))
        inputs = with_prior(model, inputs, item["dome"][None].to(device),
                            item["canvas"][None].to(device) if "canvas" in item else None)
        total += float(LOSSES[stage.loss](model(inputs), height, mask, config.loss))
        count += 1
    model.train()
    if count == 0:
        if not config.val_every and not config.val_data:
            raise ValueError(f"{config.data}: no validation items: --val-every 0 holds out no scene; give "
                             "--val-every N (every N-th scene validates) or --val-data DIR")
        raise ValueError(f"{config.data}: no validation items; lower --val-every, add scenes or give --val-data DIR")
    return total / count


def _log_images(writer, stage, inputs, height, mask, network, config, step) -> None:
    """The first item: photo, the prediction shaded, and the target reconstructed from Phi1."""
    with torch.no_grad():
        pred = network(inputs[:1])[0, 0].float().cpu().numpy()
        target = T.integrate_poisson(*structure_target(height[:1], config.loss))[0, 0].cpu().numpy()
    photo = inputs[0, :3].cpu().numpy()  # the masked photo, whatever channels follow
    m = mask[0, 0].cpu().numpy()
    shaded = [shade(np.where(m > 0, h - h[m > 0].min() if (m > 0).any() else h, 0.0)) for h in (pred, target)]
    if stage.loss == "detail":
        shaded[0] = np.clip(0.5 + pred, 0, 1).astype(np.float32)
    writer.add_image(f"{stage.name}/photo", photo, step)
    writer.add_image(f"{stage.name}/prediction_shaded", shaded[0][None], step)
    writer.add_image(f"{stage.name}/target_reconstruction_shaded", shaded[1][None], step)


def _claim_run(run_dir: Path, config: TrainConfig, resume: bool) -> None:
    path = run_dir / "config.json"
    if path.exists():
        if not resume:
            raise ConfigMismatch(
                f"{run_dir}: already holds a run; pass --resume to continue it or choose another --out"
            )
        _check_same(json.loads(path.read_text()), config.as_dict(), run_dir)
        return
    if resume:
        raise ConfigMismatch(f"{run_dir}: no run to resume (no config.json)")
    run_dir.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(path, json.dumps(config.as_dict(), indent=1).encode())


def _check_same(saved: dict, current: dict, where) -> None:
    saved, current = json.loads(json.dumps(saved)), json.loads(json.dumps(current))  # tuples -> lists
    saved_nets = [(s["name"], s["network"]) for s in saved["stages"]]
    current_nets = [(s["name"], s["network"]) for s in current["stages"]]
    if saved_nets != current_nets:
        raise ConfigMismatch(f"{where}: was trained with networks {saved_nets}, not {current_nets}; "
                             "resuming with another architecture is refused: start a new run")
    # A setting added after the run started, left at None, is the setting the run had.
    current = {k: v for k, v in current.items() if k in saved or v is not None}
    if saved != current:
        changed = sorted(k for k in set(current) | set(saved) if saved.get(k) != current.get(k))
        raise ConfigMismatch(f"{where}: the run was started with other settings ({', '.join(changed)}); "
                             "resume with the same options or start a new run")


def _data_identity(root: str, split: Split) -> dict:
    """What the model was trained on: the dataset's build record and its shards' index digests."""
    digest = hashlib.sha256()
    for shard in split.train_shards + split.val_shards:
        digest.update(shard.name.encode())
        digest.update(shard.with_name(shard.stem + ".index.json").read_bytes())
    build = Path(root) / "build.json"
    return {"path": str(Path(root).resolve()), "shards": len(split.train_shards) + len(split.val_shards),
            "validation_shards": len(split.val_shards), "index_sha256": digest.hexdigest(),
            "build": json.loads(build.read_text()) if build.exists() else None}


def _tensorboard(run_dir: Path, rank: int):
    if rank != 0:
        return None
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(run_dir / "tensorboard"))


def _init_distributed(device: str) -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world == 1:
        return 0, 1
    if not torch.distributed.is_initialized():
        torch.distributed.init_process_group(backend="nccl" if device.startswith("cuda") else "gloo")
    return torch.distributed.get_rank(), world

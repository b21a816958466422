"""Training checkpoints: one safetensors file each, written atomically (model files: relief.model).

A checkpoint is one safetensors file holding the model's and the optimizer's tensors, with
the run's state (config, stage, epoch, step, early-stopping counters) as JSON in the
header metadata, so it is replaced in one rename and can never be half old, half new.
No pickles anywhere: ``torch.load`` is never called.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file, safe_open, save_file

from relief.atomic import atomic_path


def save_checkpoint(path: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer, state: dict) -> None:
    """Write model + optimizer tensors and ``state`` (JSON-able) to ``path`` atomically."""
    tensors = {f"model.{k}": v.detach().contiguous() for k, v in model.state_dict().items()}
    opt = optimizer.state_dict()
    for index, param_state in opt["state"].items():
        for name, value in param_state.items():
            tensors[f"optim.{index}.{name}"] = (
                value.detach().contiguous() if torch.is_tensor(value) else torch.tensor(value)
            )
    meta = {"state": json.dumps(state), "param_groups": json.dumps(opt["param_groups"])}
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=meta)


def load_checkpoint(path: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer | None) -> dict:
    """Restore a checkpoint into ``model`` (and ``optimizer``); returns the saved state."""
    tensors = load_file(str(path))
    with safe_open(str(path), framework="pt") as handle:
        meta = handle.metadata()
    model.load_state_dict({k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")})
    if optimizer is not None:
        state: dict = {}
        for key, value in tensors.items():
            if key.startswith("optim."):
                _, index, name = key.split(".", 2)
                state.setdefault(int(index), {})[name] = value
        optimizer.load_state_dict({"state": state, "param_groups": json.loads(meta["param_groups"])})
    return json.loads(meta["state"])

"""Model files (``<name>.safetensors`` + ``<name>.json``, as ``relief-train`` exports them).

Weights are safetensors, the description JSON; no pickle is ever loaded.
"""

from __future__ import annotations

import json
from pathlib import Path

DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "models" / "default"
STYLES = ("l2", "l1", "normal")


class ModelError(ValueError):
    """A model file that is missing, malformed or of the wrong kind; the message names it."""


def style_path(style: str, model_dir: Path = DEFAULT_MODEL_DIR) -> Path:
    """The SNet model file of a ``--style`` in a model folder."""
    if style not in STYLES:
        raise ModelError(f"unknown style {style!r}; choose from {', '.join(STYLES)}")
    return model_dir / f"snet-{style}.safetensors"


def load_model(path: str | Path, *, device: str = "cpu"):
    """Load a model file; returns ``(network in eval mode, info dict)``.

    ``path`` may name the ``.safetensors`` or the ``.json`` file or their common stem.
    """
    import torch
    from safetensors.torch import load_file

    from relief.networks import build_network

    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".safetensors", ".json") else path
    weights, description = stem.with_suffix(".safetensors"), stem.with_suffix(".json")
    for needed in (weights, description):
        if not needed.exists():
            raise ModelError(f"{needed}: model file missing; a model is a .safetensors file with its .json beside it")
    try:
        info = json.loads(description.read_text())
    except ValueError as error:
        raise ModelError(f"{description}: not valid JSON ({error})") from None
    if info.get("format") != "photo2relief-model":
        raise ModelError(f"{description}: not a photo2relief model description")
    spec = {k: v for k, v in info.get("network", {}).items() if k != "variant"}
    try:
        network = build_network(spec)
    except (TypeError, ValueError) as error:
        raise ModelError(f"{description}: its network description does not fit this version ({error})") from None
    try:
        network.load_state_dict(load_file(str(weights)))
    except (RuntimeError, OSError) as error:
        raise ModelError(f"{weights}: weights do not fit the network in {description.name} ({str(error).splitlines()[0]})") from None
    network.to(torch.device(device)).eval()
    return network, info

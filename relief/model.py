"""Model files: ``<name>.safetensors`` (the weights) + ``<name>.json`` (what they are).

The one module that writes (:func:`save_model`, called by ``relief-train``) and reads
(:func:`load_model`) the format. The JSON holds the format name and version, the network
description (a variant of :data:`relief.networks.VARIANTS` as data), the SHA-256 of the
weights file, and whatever the trainer records (stage, style, loss, training data,
validation). Weights are safetensors; no pickle is ever loaded.
"""

from __future__ import annotations

import json
from pathlib import Path

from relief.atomic import atomic_path, sha256_of

FORMAT_NAME = "photo2relief-model"
FORMAT_VERSION = 1
DEFAULT_MODEL_DIR = Path(__file__).resolve().parent / "models" / "default"
STYLES = ("l2", "l1", "normal")


class ModelError(ValueError):
    """A model file that is missing, malformed or of the wrong kind; the message names it."""


def style_path(style: str, model_dir: Path = DEFAULT_MODEL_DIR) -> Path:
    """The SNet model file of a ``--style`` in a model folder."""
    if style not in STYLES:
        raise ModelError(f"unknown style {style!r}; choose from {', '.join(STYLES)}")
    return model_dir / f"snet-{style}.safetensors"


def model_files(path: str | Path) -> tuple[Path, Path]:
    """``(weights, description)`` of a model named by its ``.safetensors``, ``.json`` or stem."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".safetensors", ".json") else path
    return stem.with_suffix(".safetensors"), stem.with_suffix(".json")


def save_model(path: str | Path, network, variant: str, info: dict) -> tuple[Path, Path]:
    """Write a network's weights and its description atomically (weights first).

    Args:
        path: the model's stem (``RUN/models/snet-l2``) or either file name.
        network: the ``torch.nn.Module`` (a :class:`relief.networks.ReliefNet`).
        variant: its variant name in :data:`relief.networks.VARIANTS`.
        info: JSON-serialisable facts to record (stage, style, loss, data, ...).
    Returns:
        ``(weights, description)`` paths.
    """
    from safetensors.torch import save_file

    from relief.networks import VARIANTS

    weights, description = model_files(path)
    with atomic_path(weights) as tmp:
        save_file({k: v.detach().contiguous() for k, v in network.state_dict().items()}, str(tmp))
    spec = {"variant": variant, **VARIANTS[variant]}
    record = {**info, "format": FORMAT_NAME, "version": FORMAT_VERSION,
              "network": json.loads(json.dumps(spec)), "weights_sha256": sha256_of(weights)}
    with atomic_path(description) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
    return weights, description


def read_model_info(path: str | Path) -> dict:
    """The description of a model file, checked for format; :class:`ModelError` if it is not one."""
    weights, description = model_files(path)
    for needed in (weights, description):
        if not needed.is_file():
            raise ModelError(f"{needed}: model file missing; a model is a .safetensors file with its .json beside it")
    try:
        info = json.loads(description.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise ModelError(f"{description}: not valid JSON ({error}); use a .json written by relief-train") from None
    if not isinstance(info, dict) or info.get("format") != FORMAT_NAME:
        raise ModelError(f"{description}: not a {FORMAT_NAME} description; use a .json written by relief-train")
    if info.get("version", FORMAT_VERSION) > FORMAT_VERSION:
        raise ModelError(f"{description}: model format version {info['version']} is newer than this "
                         f"photo2relief reads ({FORMAT_VERSION}); update photo2relief")
    return info


def load_model(path: str | Path, *, device: str = "cpu"):
    """Load a model file; returns ``(network in eval mode, info dict)``.

    ``path`` may name the ``.safetensors`` or the ``.json`` file or their common stem. The
    weights file's SHA-256 is checked against the description when it records one.
    """
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from relief.networks import build_network

    weights, description = model_files(path)
    info = read_model_info(path)
    expected = info.get("weights_sha256")
    if expected is not None and sha256_of(weights) != expected:
        raise ModelError(f"{weights}: the weights do not match the checksum in {description.name} (corrupted or "
                         "replaced); restore both files from the same relief-train export")
    spec = {k: v for k, v in info.get("network", {}).items() if k != "variant"}
    try:
        network = build_network(spec)
    except (TypeError, ValueError) as error:
        raise ModelError(f"{description}: its network description does not fit this version ({error})") from None
    try:
        network.load_state_dict(load_file(str(weights)))
    except (RuntimeError, OSError, SafetensorError) as error:
        raise ModelError(f"{weights}: weights do not load into the network in {description.name} "
                         f"({str(error).splitlines()[0] if str(error) else type(error).__name__}); "
                         "restore the file from its relief-train export") from None
    network.to(torch.device(device)).eval()
    return network, info

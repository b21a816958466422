"""``relief-soup``: one model file from the uniform average of several networks' weights.

A model soup (Wortsman et al., "Model soups: averaging weights of multiple fine-tuned models
improves accuracy without increasing inference time", ICML 2022): networks fine-tuned from
one start lie in one basin of the loss, and the average of their weights is a network of the
same size that is often better than each of them. Here the ingredients are the SNets of one
``relief-train`` run (the L2s network and the L1s and Ln networks fine-tuned from it): on the
held-out v3 scenes the soup of v3.3's three scored better than each on every figure
(docs/training.md).

Batch-norm statistics are averaged like the weights (the ingredients differ by one epoch of
fine-tuning at a small rate, so their statistics are close). The soup is written by
:func:`relief.model.save_model`, its description recording every ingredient.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from relief.atomic import sha256_of
from relief.model import STYLES, ModelError, load_model, model_files, save_model

# What every ingredient must share: the network, and what the prediction reads from the
# description (the loss' Phi1 strength, the training resolution).
SHARED_KEYS = ("network", "loss_params", "trained_resolution")


def soup_state(states: list[dict]) -> dict:
    """The uniform average of ``states`` (torch state dicts with the same keys and shapes):
    floating tensors averaged in float64 and cast back; integer ones (batch norm's counts of
    batches seen) the largest. :class:`ValueError` if they differ in keys or shapes."""
    import torch

    if not states:
        raise ValueError("a soup needs at least one state")
    keys = list(states[0])
    for index, state in enumerate(states[1:], start=2):
        if list(state) != keys:
            raise ValueError(f"ingredient {index} has other parameters than the first")
        for key in keys:
            if state[key].shape != states[0][key].shape:
                raise ValueError(f"ingredient {index}'s {key} is {tuple(state[key].shape)}, "
                                 f"the first's {tuple(states[0][key].shape)}")
    soup = {}
    for key in keys:
        first = states[0][key]
        if first.is_floating_point():
            soup[key] = (torch.stack([s[key].double() for s in states]).mean(dim=0)).to(first.dtype)
        else:
            soup[key] = torch.stack([s[key] for s in states]).max(dim=0).values
    return soup


def make_soup(models: list[str | Path], out: str | Path, *, style: str | None = None) -> tuple[Path, Path]:
    """Write the soup of the model files ``models`` (two or more SNets of one network, loss
    parameters and training resolution) to ``out`` (a stem or file name); its style is
    ``style`` or the first ingredient's. Returns ``(weights, description)``;
    :class:`ModelError` naming the file that does not fit."""
    if len(models) < 2:
        raise ModelError("a soup needs two model files or more")
    networks, infos = zip(*(load_model(path) for path in models))
    for path, info in zip(models, infos):
        if info.get("stage") == "dnet":
            raise ModelError(f"{path}: a DNet; a soup is made of SNets")
    first = infos[0]
    for path, info in zip(models[1:], infos[1:]):
        for key in SHARED_KEYS:
            if info.get(key) != first.get(key):
                raise ModelError(f"{path}: its {key} differs from {models[0]}'s; a soup's ingredients share "
                                 f"{', '.join(SHARED_KEYS)}")
    style = style or first.get("style")
    if style not in STYLES:
        raise ModelError(f"unknown style {style!r}; choose from {', '.join(STYLES)}")
    network = networks[0]
    network.load_state_dict(soup_state([n.state_dict() for n in networks]))
    ingredients = [{"model": str(path), "weights_sha256": sha256_of(model_files(path)[0]), "stage": info.get("stage"),
                    "style": info.get("style"), "loss": info.get("loss"), "validation": info.get("validation")}
                   for path, info in zip(models, infos)]
    info = {key: value for key, value in first.items()
            if key not in ("format", "version", "network", "weights_sha256", "validation", "loss")}
    info.update({"stage": "soup", "style": style, "soup_of": ingredients})
    return save_model(out, network, first["network"]["variant"], info)


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.argument("models", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--out", required=True, type=click.Path(dir_okay=False),
              help="The soup's model file (.safetensors; its .json is written beside it).")
@click.option("--style", type=click.Choice(STYLES), help="The style it is shipped as [default: the first model's].")
def main(models, out, style):
    """Average the weights of two or more SNet model files of one run (a model soup) into one."""
    if len(models) < 2:
        raise click.UsageError("MODELS: a soup needs two model files or more")
    try:
        weights, description = make_soup(list(models), out, style=style)
    except ModelError as error:
        raise click.ClickException(str(error)) from None
    info = json.loads(Path(description).read_text())
    click.echo(json.dumps({"out": str(weights), "style": info["style"], "ingredients": len(info["soup_of"]),
                           "weights_sha256": info["weights_sha256"]}))

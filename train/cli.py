"""``relief-train``: train SNet (three styles) and DNet on a shard folder."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import click

from relief.cli.common import (
    device_option,
    out_option,
    prepare_out,
    resolve_device,
    setting_options,
    settings_from_cli,
    shards_or_exit,
    verbosity_options,
    write_report,
)
from relief.logs import quiet_process
from train.config import PAPER_STAGES, TrainConfig
from train.losses import LossParams


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.argument("data", type=click.Path(exists=True, file_okay=False))
@out_option("Run folder: checkpoints, logs, exported models, relief-train.json.", dest="run_dir")
@click.option("--resume", is_flag=True, help="Continue the run in --out where it stopped.")
@click.option("--stages", default=",".join(s.name for s in PAPER_STAGES), help="Stages to run, in order.")
@click.option("--epochs", help="Override epoch counts: N for every stage, or per stage as snet-l2=60,dnet=20.")
@click.option("--snet", default="snet", help="SNet variant (relief.networks.VARIANTS).")
@click.option("--dnet", default="dnet", help="DNet variant.")
@setting_options(TrainConfig)
@setting_options(LossParams)
@device_option
@click.option("--max-steps", type=click.IntRange(min=1), help="Stop after this many steps (resume later).")
@verbosity_options
def main(data, run_dir, resume, stages, epochs, snet, dnet, device, max_steps, quiet, verbose, **params):
    """Train the structure network (L2s, then L1s and Ln fine-tuning) and the detail network on
    the shards in DATA (a `datagen build --out` folder); checkpoints, logs and models go to --out."""
    from relief.networks import VARIANTS
    from train.trainer import ConfigMismatch, train

    loss = settings_from_cli(LossParams, params)
    for name, variant in (("--snet", snet), ("--dnet", dnet)):
        if variant not in VARIANTS:
            raise click.UsageError(f"{name}: unknown network variant {variant!r}; choose from {', '.join(VARIANTS)}")
    if VARIANTS[snet].get("canvas"):
        # A canvas network reads relief-canvas's files: all of them sound, before any work.
        from relief.canvas_store import canvas_problem
        from relief.shards import list_shards

        folders = [data] + ([Path(params["val_data"])] if params.get("val_data") else [])
        problems = [p for folder in folders for p in (canvas_problem(shard) for shard in list_shards(folder)) if p]
        if problems:
            for line in problems[:10]:
                click.echo(f"error: {line}", err=True)
            raise click.UsageError(f"--snet {snet}: {len(problems)} shard(s) without sound canvases; run "
                                   f"relief-canvas {data} first")
    device = resolve_device(device)
    wanted = [s.strip() for s in stages.split(",") if s.strip()]
    known = {s.name: s for s in PAPER_STAGES}
    unknown = [s for s in wanted if s not in known]
    if unknown:
        raise click.UsageError(f"--stages: unknown stage(s) {', '.join(unknown)}; choose from {', '.join(known)}")
    per_stage = _epochs(epochs, wanted)
    chosen = []
    for name in wanted:
        stage = known[name]
        network = snet if stage.network == "snet" else dnet
        stage = replace(stage, network=network, epochs=per_stage.get(name, stage.epochs))
        if stage.init_from and stage.init_from not in wanted:
            stage = replace(stage, init_from=None)
        chosen.append(stage)
    config = settings_from_cli(TrainConfig, params, data=str(Path(data).resolve()), stages=tuple(chosen), loss=loss)
    val_data = config.val_data
    if not config.val_every and not val_data:
        raise click.UsageError("--val-every 0 holds out no scene, so nothing would validate; give --val-every N "
                               "(every N-th scene validates) or --val-data DIR")
    if val_data:
        config = replace(config, val_data=str(Path(val_data).resolve()))
    if config.init_model:
        from relief.model import ModelError, read_model_info

        try:
            read_model_info(config.init_model)
        except ModelError as error:
            raise click.UsageError(f"--init-model: {error}") from None
        config = replace(config, init_model=str(Path(config.init_model).resolve()))
    prepare_out(run_dir)
    shards_or_exit(Path(data), "trained")
    if val_data:
        shards_or_exit(Path(val_data), "trained")
    try:
        with quiet_process(verbose):  # torch's C++ warnings (gloo, DDP) unless --verbose
            results = train(config, run_dir, resume=resume, device=device, progress=not quiet, max_steps=max_steps)
    except (ConfigMismatch, ValueError) as error:
        raise click.ClickException(str(error)) from None
    write_report(run_dir, "relief-train", {"config": config.as_dict(), "validation_loss": results,
                                           "finished_stages": sorted(results)})
    click.echo(json.dumps({"validation_loss": results}), err=True)
    sys.exit(0)


def _epochs(text: str | None, stages: list[str]) -> dict[str, int]:
    """``--epochs``: N for every stage, or ``stage=N,...``; a usage error for anything else."""
    if not text:
        return {}
    try:
        if "=" in text:
            epochs = {name.strip(): int(value) for name, value in (item.split("=") for item in text.split(","))}
        else:
            epochs = {name: int(text) for name in stages}
    except ValueError:
        raise click.UsageError(f"--epochs must be N or stage=N,...; got {text!r}") from None
    unknown = set(epochs) - set(stages)
    if unknown:
        raise click.UsageError(f"--epochs names stage(s) not run: {', '.join(sorted(unknown))}")
    if any(count < 1 for count in epochs.values()):
        raise click.UsageError(f"--epochs must be at least 1 per stage, got {text!r}")
    return epochs

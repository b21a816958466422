"""``relief-predict``: a folder (or list) of photos of people to finished reliefs.

The command-line face of :mod:`relief.pipeline`: its options are :class:`PredictConfig`'s
and :class:`ExportOptions`' fields (:func:`relief.cli.common.setting_options`). One bad
photo is reported in one line and skipped; the exit code is 1 when any failed and a final
line says how many. The networks load once per run.
"""

from __future__ import annotations

import sys
from dataclasses import asdict
from pathlib import Path

import click
import numpy as np
from PIL import Image
from tqdm import tqdm

from relief.cli.common import (
    CONTEXT,
    FAILED,
    device_option,
    export_from,
    export_options,
    fail,
    interrupt_exits,
    one_line,
    out_option,
    prepare_out,
    resolve_device,
    run_input,
    setting_options,
    settings_from_cli,
    show_progress,
    third_party_quiet,
    verbosity_options,
    write_report,
)
from relief.logs import quiet_process
from relief.model import ModelError
from relief.photos import read_photo
from relief.pipeline import SHEET_NAME, PhotoRunner, check_outputs, collect_photos
from relief.predict import PredictConfig
from relief.sheets import contact_sheet

SHEET_THUMB = 200
COMMAND = "relief-predict"
REPORT = f"{COMMAND}.json"


def sheet_of_results(rows: list[tuple[Path, Path, Path]], out: Path) -> None:
    """One row per photo: the photo, its mask and the shaded relief."""
    tiles = [[read_photo(photo).rgb, np.asarray(Image.open(mask).convert("RGB")),
              np.asarray(Image.open(preview).convert("RGB"))] for photo, mask, preview in rows]
    contact_sheet(tiles, [photo.name for photo, _, _ in rows], out, cell=(SHEET_THUMB, SHEET_THUMB))


@click.command(context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("Output folder.")
@setting_options(PredictConfig)
@device_option
@export_options
@verbosity_options
def main(inputs, out_dir, device, quiet, verbose, **params):
    """Turn photographs of people into bas-reliefs (height maps, preview, meshes)."""
    # The preview is always written: the contact sheet shows it.
    export = export_from(params, always=("preview",))
    config = settings_from_cli(PredictConfig, params, device=resolve_device(device), export=export)
    collected, problems = collect_photos(list(inputs))
    photos, clashes = check_outputs(collected, out_dir, config, run_files=(SHEET_NAME, REPORT))
    problems += clashes
    prepare_out(out_dir)
    with quiet_process(verbose), interrupt_exits():
        sys.exit(_run_photos(photos, problems, out_dir, config, quiet=quiet, verbose=verbose,
                             inputs={photo.resolve() for photo in collected}))


def _run_photos(photos, problems, out_dir: Path, config: PredictConfig, *, quiet: bool, verbose: bool,
                inputs: set[Path]) -> int:
    """The batch after validation; returns the exit code. ``inputs``: every photo given,
    refused ones too (none is ever overwritten)."""
    try:
        with third_party_quiet(verbose):
            runner = PhotoRunner(config, verbose=verbose)
    except (ModelError, RuntimeError) as error:
        fail(str(error))
        return 1
    try:
        return _run_with(runner, photos, problems, out_dir, config, quiet=quiet, inputs=inputs)
    finally:
        runner.close()


def _run_with(runner: PhotoRunner, photos, problems, out_dir: Path, config: PredictConfig, *, quiet: bool,
              inputs: set[Path]) -> int:
    failed, done, results = len(problems), [], {}
    for message in problems:
        fail(message)
        results[message.split(": ", 1)[0]] = {"status": "failed", "error": message}
    bar = tqdm(photos, unit="photo", disable=not show_progress(quiet, len(photos)), file=sys.stderr, dynamic_ncols=True)
    for index, photo in enumerate(bar):
        if index + 1 < len(photos):
            runner.read_ahead(photos[index + 1])
        result = run_input(photo, lambda photo=photo: runner.run(photo, out_dir), results)
        if result is FAILED:
            failed += 1
            continue
        for warning in result.warnings:
            tqdm.write(f"warning: {one_line(f'{photo}: {warning}')}", file=sys.stderr)
        results[str(photo)] = {"status": "done", "report": str(out_dir / f"{photo.stem}.json")}
        shown = result.instances_file if config.mask_only else result.export.files["preview"]
        done.append((photo, Path(result.mask_file), Path(shown)))
    summary = f"{len(done)} of {len(photos) + len(problems)} photo(s) done, {failed} failed; outputs in {out_dir}"
    try:
        if done and (out_dir / SHEET_NAME).resolve() in inputs:
            click.echo(f"warning: {one_line(out_dir / SHEET_NAME)}: not written, a photo has that name", err=True)
        elif done:
            sheet_of_results(done, out_dir / SHEET_NAME)
        write_report(out_dir, COMMAND, {"config": asdict(config), "model": runner.model_id,
                                                 "photos": results, "summary": summary})
    except OSError as error:
        fail(f"{out_dir}: cannot write the contact sheet or report ({error.strerror or error}); free space")
        failed += 1
    click.echo(summary, err=True)
    return 1 if failed else 0

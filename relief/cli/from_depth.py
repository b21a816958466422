"""``relief-from-depth``: depth or height maps to finished bas-reliefs (the classical path).

Each input is compressed in the gradient domain with Phi1, integrated, held flat at zero
outside its mask and exported (height maps, preview, meshes). A bad input is reported in
one line and skipped; the exit code is 1 when any input failed.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import click
import numpy as np
from tqdm import tqdm

from relief import __version__
from relief.atomic import write_bytes_atomic
from relief.cli.common import (
    CONTEXT,
    FAILED,
    export_from,
    export_options,
    interrupt_exits,
    one_line,
    out_option,
    prepare_out,
    run_input,
    setting_options,
    settings_from_cli,
    show_progress,
    verbosity_options,
    write_report,
)
from relief.core import depth_to_height, relief_from_height
from relief.export import ExportOptions, draft_warnings, export_relief
from relief.io import InputError, read_height_map, read_mask
from relief.masks import MASK_SUFFIX, sidecar_mask_path
from relief.outputs import export_files
from relief.settings import check, setting

# Without a known pixel size, the map's value range is assumed to span this share of the
# image's long side: a bust or figure about as deep as a quarter of the picture is wide.
ASSUMED_RANGE_SHARE = 0.25
COMMAND = "relief-from-depth"
REPORT = f"{COMMAND}.json"


@dataclass(frozen=True)
class FromDepthConfig:
    """Every setting of one ``relief-from-depth`` run; saved as ``relief-from-depth.json``.

    Attributes:
        kind: ``depth`` (larger values are farther) or ``height`` (larger is nearer).
        pixel_size: the length one pixel spans, in the unit of the map's values; None reads
            the EXR ``pixel_size`` attribute or, failing that, assumes the value range spans
            a quarter of the long side (with a warning).
        alpha: the Phi1 compression strength (slopes in pixel units); small slopes are
            scaled by ``alpha / 2``, every slope ends below 1.
        export: how the reliefs are written.
    """

    kind: str = setting("depth", kind="choice", choices=("depth", "height"),
                        help="depth: larger is farther; height: larger is nearer.")
    pixel_size: float | None = setting(None, kind="float", low=0, low_open=True, optional=True,
                                       default_text="the EXR pixel_size attribute, else estimated",
                                       help="Length of one pixel in the map's value units.")
    alpha: float = setting(4.0, kind="float", low=0, low_open=True, help="Gradient compression strength of Phi1.")
    export: ExportOptions = field(default_factory=ExportOptions)

    def __post_init__(self):
        check(self)


def relief_for_file(path: Path, config: FromDepthConfig, *, mask_path: Path | None = None) -> tuple[np.ndarray, dict]:
    """The relief (pixel units, background 0) of one depth or height file, and notes on it.

    The subject mask is ``mask_path`` if given, else ``<stem>.mask.png`` beside the input if
    present; non-finite pixels are always background. Without any of these there is no
    background and the relief's lowest point is 0.
    """
    values, info = read_height_map(path)
    finite = np.isfinite(values)
    notes: dict = {"input": str(path)}
    if mask_path is None:
        mask_path = sidecar_mask_path(path, None)
    mask = None
    if mask_path is not None:
        mask = read_mask(mask_path, values.shape) & finite
        notes["mask"] = str(mask_path)
        if not mask.any():
            raise InputError(f"{mask_path}: the mask covers only pixels without a value in {path}; fix the mask")
    elif not finite.all():
        mask = finite
        notes["mask"] = "finite pixels"

    pixel_size = config.pixel_size or info.get("pixel_size")
    if pixel_size is None:
        subject = values[mask] if mask is not None else values[finite]
        value_range = float(np.percentile(subject, 99.5) - np.percentile(subject, 0.5))
        if value_range <= 0:
            value_range = float(subject.max() - subject.min())
        if value_range <= 0:
            raise InputError(f"{path}: the map is constant, so it holds no relief; check that the right file was given")
        pixel_size = value_range / (ASSUMED_RANGE_SHARE * max(values.shape))
        notes["warning"] = (f"no pixel size known; assumed {pixel_size:.4g} value units per pixel "
                            "(pass --pixel-size to set it)")
    notes["pixel_size"] = float(pixel_size)

    depth = values if config.kind == "depth" else -values
    height = depth_to_height(np.where(finite, depth, np.nan), pixel_size)
    relief = relief_from_height(height, alpha=config.alpha, mask=mask)
    return relief, notes


def run(inputs: list[Path], out_dir: Path, config: FromDepthConfig, *, mask_path: Path | None = None,
        quiet: bool = False, echo=click.echo) -> int:
    """Process every input; returns the number that failed. Each map's JSON is written last,
    and a map that fails leaves none of its outputs."""
    out_dir.mkdir(parents=True, exist_ok=True)
    failed, results, stems = 0, {}, {}
    inputs_and_masks = {p.resolve() for p in inputs if p.exists()}
    inputs_and_masks |= {m.resolve() for p in inputs if (m := sidecar_mask_path(p, None)) is not None}
    if mask_path is not None:
        inputs_and_masks.add(mask_path.resolve())
    report_file = (out_dir / REPORT).resolve()
    progress = tqdm(inputs, unit="map", disable=not show_progress(quiet, len(inputs)), file=sys.stderr)
    # The adaptive mesh is triangulated in a process beside this one while the height maps
    # and the preview are written, as in relief-predict (relief.triangulate).
    triangulator = None
    if config.export.adaptive_mesh:
        from relief.triangulate import TriangulationWorker

        triangulator = TriangulationWorker()
    try:
        for path in progress:
            def work(path=path):
                started = time.perf_counter()
                if path.stem in stems and stems[path.stem] != path:
                    raise InputError(f"{path}: has the same name as {stems[path.stem]}, whose outputs it would "
                                     "overwrite; rename one of them")
                stems[path.stem] = path
                for output in export_files(out_dir, path.stem, config.export.formats):
                    if output.resolve() in inputs_and_masks or output.resolve() == report_file:
                        raise InputError(f"{path}: its output {output.name} would overwrite "
                                         f"{'the run report' if output.resolve() == report_file else 'an input'}; "
                                         "rename the input or choose another --out")
                relief, notes = relief_for_file(path, config, mask_path=mask_path)
                solve_seconds = time.perf_counter() - started
                report = export_relief(relief, out_dir, path.stem, config.export, triangulator=triangulator)
                warnings = [notes["warning"]] if "warning" in notes else []
                warnings += draft_warnings(report, config.export)
                if warnings:
                    notes["warning"] = "; ".join(warnings)
                summary = {**notes, **report.as_dict(), "version": __version__}
                summary["seconds"] = {"relief": solve_seconds, **report.seconds}
                write_bytes_atomic(out_dir / f"{path.stem}.json", json.dumps(summary, indent=2).encode())
                return notes

            notes = run_input(path, work, results)
            if notes is FAILED:
                failed += 1
                continue
            if "warning" in notes:
                warning = f"{path}: {notes['warning']}"
                tqdm.write(f"warning: {one_line(warning)}", file=sys.stderr)
            results[str(path)] = {"status": "done", "report": str(out_dir / f"{path.stem}.json")}
    finally:
        if triangulator is not None:
            triangulator.close()
    line = f"{len(inputs) - failed} of {len(inputs)} map(s) done, {failed} failed; outputs in {out_dir}"
    try:
        write_report(out_dir, COMMAND, {"config": asdict(config), "inputs": results, "summary": line})
    except OSError as error:
        tqdm.write(
            f"error: {out_dir}: cannot write the run report ({error.strerror or error}); free space", file=sys.stderr
        )
        failed += 1
    echo(line, err=True)
    return failed


@click.command(context_settings=CONTEXT)
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@out_option("Output folder.")
@click.option(
    "--mask",
    "mask_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help=f"Subject mask for a single input (non-zero = subject). Otherwise <stem>{MASK_SUFFIX} beside each "
    "input is used if present.",
)
@setting_options(FromDepthConfig)
@export_options
@verbosity_options
def main(inputs, out_dir, mask_path, quiet, verbose, **params):
    """Turn depth or height maps (EXR, 16-bit PNG, TIFF, NPY) into bas-reliefs."""
    if mask_path is not None and len(inputs) > 1:
        raise click.UsageError(
            f"--mask applies to one input, got {len(inputs)}; name masks <stem>{MASK_SUFFIX} instead"
        )
    export = export_from(params)
    config = settings_from_cli(FromDepthConfig, params, export=export)
    prepare_out(out_dir)
    with interrupt_exits():
        failed = run(list(inputs), out_dir, config, mask_path=mask_path, quiet=quiet)
    sys.exit(1 if failed else 0)

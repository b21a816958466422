"""``relief-canvas DATA``: the face and body canvases of every photo in a shard folder, beside the shards
(:mod:`relief.canvas_store`), for relief-train and relief-eval.

Resumable: a shard whose canvases are sound is skipped, so rerunning the command after an
interruption, or after the build added shards, does only what is missing; a shard that has
changed since its canvases were made, or canvases of an older version, are made again. A
shard that cannot be read is reported in one line and the others go on (exit code 1).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from relief.cli.common import CONTEXT, fail, interrupt_exits, show_progress, verbosity_options
from relief.logs import quiet_process


@click.command(context_settings=CONTEXT)
@click.argument("data", type=click.Path(exists=True, file_okay=False, path_type=Path))
@verbosity_options
def main(data: Path, quiet: bool, verbose: bool):
    """Compute the face and body canvases of every photo under DATA (rerun to resume)."""
    # TensorFlow Lite writes to file descriptor 2 from its own threads: only our lines pass.
    with quiet_process(verbose):
        _canvases(data, quiet, verbose)


def _canvases(data: Path, quiet: bool, verbose: bool):
    from tqdm import tqdm

    from relief.canvas import BodyPoser, FaceMesher
    from relief.canvas_store import canvas_problem, shard_canvases, write_canvases
    from relief.persons import PersonSegmenter
    from relief.shards import ShardError, list_shards

    shards = list_shards(data)
    if not shards:
        fail(f"{data}: no shards found; build a dataset with `datagen build --out {data}`")
        sys.exit(1)
    todo = [shard for shard in shards if canvas_problem(shard) is not None]
    # The detectors load only when there is work (a finished folder costs nothing to check).
    segmenter, mesher, poser = (PersonSegmenter(verbose=verbose), FaceMesher(), BodyPoser()) if todo \
        else (None, None, None)
    done, failed, started = 0, 0, time.perf_counter()
    with interrupt_exits():
        for shard in tqdm(todo, unit="shard", disable=not show_progress(quiet, len(todo)), file=sys.stderr):
            try:
                arrays, photos = shard_canvases(shard, segmenter, mesher, poser)
                write_canvases(shard, arrays, photos)
                done += 1
            except (ShardError, OSError, ValueError) as error:
                tqdm.write(f"error: {shard}: {error}", file=sys.stderr)
                failed += 1
    click.echo(json.dumps({"shards": len(shards), "made": done, "already_sound": len(shards) - len(todo),
                           "failed": failed, "seconds": round(time.perf_counter() - started, 1)}), err=True)
    sys.exit(1 if failed else 0)

"""The ``datagen`` command."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from datagen.shards import verify_dataset


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main():
    """Build and check Photo2Relief's synthetic datasets."""


@main.command()
@click.argument("root", type=click.Path(exists=True, file_okay=False, path_type=Path))
def verify(root: Path):
    """Check every shard under ROOT against its index; list bad members; exit 1 on any."""
    report = verify_dataset(root)
    bad = {shard: problems for shard, problems in report.items() if problems}
    for problems in bad.values():
        for line in problems:
            click.echo(line)
    click.echo(f"{len(report) - len(bad)} of {len(report)} shard(s) sound", err=True)
    if not report:
        click.echo(f"{root}: no shards found", err=True)
    sys.exit(1 if bad or not report else 0)

"""What every command shares: the export options, --device, --quiet/--verbose, the output
folder, the run report and quiet third-party libraries (see ``docs/cli.md``).

Every option is validated before any work starts; a bad value is a usage error (exit 2)
with one line naming the option and the fix.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import sys
import threading
from dataclasses import replace
from pathlib import Path

import click

from relief import __version__
from relief.atomic import PARTIAL_MARK, partial_writer_alive, recording_writes, remove_written, write_bytes_atomic
from relief.export import ExportOptions
from relief.io import InputError
from relief.logs import third_party_quiet  # noqa: F401 - re-exported for the commands
from relief.settings import Setting, SettingError, from_text, settings

CONTEXT = {"help_option_names": ["-h", "--help"], "show_default": True}


def setting_options(cls, *, skip: tuple[str, ...] = ()):
    """A decorator adding one click option per described field of ``cls`` (:mod:`relief.settings`).

    Each option's destination is the field's name; types and choices come from the
    setting, limits are checked by :func:`settings_from_cli`. A setting whose default
    depends on another one given (``instead_of``) defaults to None here and is decided
    there.
    """
    def decorate(command):
        for described in reversed([s for s in settings(cls) if s.name not in skip]):
            command = _option(described, grouped=_grouped(cls))(command)
        return command

    return decorate


def _grouped(cls) -> set[str]:
    """The fields that replace or are replaced by another (their CLI default is None)."""
    return {name for s in settings(cls) if s.instead_of for name in (s.name, s.instead_of)}


def _option(described: Setting, *, grouped: set[str]):
    text = described.help
    note = described.limits_text() or described.unit
    if note:
        text = f"{text[:-1]} ({note})." if text.endswith(".") else f"{text} ({note})"
    default = described.default
    if described.name in grouped or described.default_text:
        if default is not None:
            text += f" [default: {default:g}]" if isinstance(default, float) else f" [default: {default}]"
        elif described.default_text:
            text += f" [default: {described.default_text}]"
        default = None
    kind = described.kind
    names = [described.flag, described.name]
    if kind == "flag":
        if default:  # on unless turned off: --name/--no-name
            return click.option(f"{described.flag}/--no-{described.flag[2:]}", described.name, default=True,
                                help=text)
        return click.option(*names, is_flag=True, default=bool(default), help=text)
    if kind == "choice":
        return click.option(*names, type=click.Choice(described.choices), default=default, help=text)
    if kind == "formats":
        return click.option(*names, default=",".join(default), help=f"{text} Comma-separated, from "
                            f"{','.join(described.choices)}.")
    if kind == "ids":
        return click.option(*names, metavar="IDS", default=None, help=text)
    if kind == "path":
        return click.option(*names, default=default, help=text, type=click.Path(
            exists=True, file_okay=not described.folder, dir_okay=described.folder, path_type=Path))
    if described.zero_is_none and default is None and described.name not in grouped:
        default = 0
    return click.option(*names, type=float if kind == "float" else int, default=default, help=text)


def settings_from_cli(cls, params: dict, **fixed):
    """An instance of ``cls`` from the parsed options of :func:`setting_options` (removed
    from ``params``) and ``fixed`` values; a usage error naming the flag for a bad value."""
    described = settings(cls)
    flags = {s.name: s.flag for s in described}
    values = {}
    for s in described:
        if s.name not in params:
            continue
        value = params.pop(s.name)
        if s.kind in ("formats", "ids") and value is not None:
            try:
                value = from_text(s, value)
            except SettingError as error:
                raise click.UsageError(error.worded(s.flag)) from None
        elif s.kind == "path" and value is not None:
            value = str(value)
        elif s.zero_is_none and value == 0:
            value = None
        values[s.name] = value
    for s in described:
        if not s.instead_of or s.name not in values:
            continue
        mine, other = values[s.name], values.get(s.instead_of)
        if mine is not None and other is not None:
            raise click.UsageError(f"give {flags[s.instead_of]} or {s.flag}, not both")
        if mine is None and other is None:
            values[s.instead_of] = next(o.default for o in described if o.name == s.instead_of)
        elif mine is not None:
            values[s.instead_of] = None
    try:
        return cls(**values, **fixed)
    except SettingError as error:
        raise click.UsageError(error.worded(flags.get(error.setting.name, error.setting.name))) from None


def export_options(command):
    """The export options of relief-predict and relief-from-depth (:class:`ExportOptions`'s fields)."""
    return setting_options(ExportOptions)(command)


def export_from(params: dict, *, always: tuple[str, ...] = ()) -> ExportOptions:
    """The :class:`ExportOptions` of the parsed export options (``always``: formats always
    written); a usage error for a bad value."""
    options = settings_from_cli(ExportOptions, params)
    if always:
        options = replace(options, formats=tuple(sorted(set(options.formats) | set(always))))
    return options


def positive(name: str, value: float | None, *, allow_none: bool = True) -> float | None:
    """``value`` if it is a finite number above 0 (or None when allowed); else a usage error naming ``name``."""
    if value is None and allow_none:
        return None
    if value is None or not math.isfinite(value) or value <= 0:
        raise click.UsageError(f"{name} must be a finite number above 0, got {value}")
    return value


def device_option(command):
    return click.option("--device", type=click.Choice(["auto", "cpu", "cuda"]), default="auto",
                        help="Where the networks run: auto picks cuda when a CUDA GPU is there, else cpu.")(command)


def resolve_device(choice: str) -> str:
    """``cpu`` or ``cuda``; a usage error for ``cuda`` on a machine without CUDA."""
    import torch

    available = torch.cuda.is_available()
    if choice == "cuda" and not available:
        raise click.UsageError(
            "--device cuda: no CUDA GPU is available here (torch sees none); use --device cpu or auto"
        )
    return "cuda" if choice == "cuda" or (choice == "auto" and available) else "cpu"


def verbosity_options(command):
    command = click.option("--verbose", is_flag=True, help="Also show the log lines of third-party libraries.")(command)
    return click.option("--quiet", "--no-progress", "quiet", is_flag=True, help="No progress bar.")(command)


def out_option(help: str, *, dest: str = "out_dir", default: str | None = None, required: bool | None = None):
    """``--out DIR``, the same in every command: required unless it has a ``default`` (or
    ``required=False``); an empty value (``--out ""``, which would silently mean the current
    folder) is a usage error."""
    def to_path(ctx, param, value):
        if value is None:
            return None
        if not value.strip():
            raise click.BadParameter("is empty; name a folder (. for the current one)")
        return Path(value)

    return click.option(
        "--out",
        dest,
        type=click.Path(file_okay=False),
        required=default is None if required is None else required,
        default=default,
        callback=to_path,
        help=help,
    )


def prepare_out(out_dir: Path) -> list[str]:
    """Create the output folder and check it can be written, before any work.

    Removes temporary files that killed runs left (``.<name>.partial-<pid>...``, pid gone)
    and returns their names. Raises a usage error for a folder that cannot be made or written.
    """
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write-test{PARTIAL_MARK}{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        raise click.UsageError(
            f"--out {out_dir}: cannot write there ({error.strerror or error}); choose a folder you can write to"
        ) from None
    removed = []
    for leftover in out_dir.glob(f".*{PARTIAL_MARK}*"):
        if not partial_writer_alive(leftover):
            leftover.unlink(missing_ok=True)
            removed.append(leftover.name)
    return removed


def write_report(out_dir: Path, command: str, payload: dict) -> Path:
    """``<out>/<command>.json``: the run's configuration, inputs, results and version."""
    path = out_dir / f"{command}.json"
    write_bytes_atomic(path, json.dumps({"command": command, "version": __version__, **payload}, indent=2,
                                        default=str).encode())
    return path


def shards_or_exit(root: Path, nothing: str) -> list[Path]:
    """The shards under ``root``, or (exit 1) one error line per shard that cannot be used and
    a summary saying ``nothing`` was done: results over part of a dataset would mislead."""
    from relief.shards import check_shards

    shards, problems = check_shards(root)
    if problems:
        for line in problems:
            fail(line)
        click.echo(f"{len(problems)} problem(s) with the shards in {root}; nothing {nothing}", err=True)
        sys.exit(1)
    return shards


def show_progress(quiet: bool, count: int) -> bool:
    """A progress bar for a batch: not with --quiet, not for one input, and only on a terminal
    (a log or a pipe would collect every redraw as a line)."""
    try:
        terminal = sys.stderr.isatty()
    except (AttributeError, ValueError):
        terminal = False
    return not quiet and count > 1 and terminal


def fail(message: str) -> None:
    """One error line on stderr (control characters in it escaped: it stays one line)."""
    click.echo(f"error: {one_line(message)}", err=True)


def one_line(text: str) -> str:
    """``text`` with newlines and other control characters escaped, so that a file name
    holding them cannot split a message or forge another line.

    >>> one_line("a\\nb.jpg: bad")
    'a\\\\nb.jpg: bad'
    """
    return "".join(repr(c)[1:-1] if (ord(c) < 32 or ord(c) == 127) else c for c in str(text))


def error_text(error: BaseException, path: Path) -> str:
    """The one-line message for an input that failed: its own for a bad input, a reason and a
    fix for a write that failed, the error's type and text for anything unforeseen."""
    if isinstance(error, OSError) and not isinstance(error, InputError):
        reason = {errno.ENOSPC: "the disk is full; free space or choose another --out",
                  errno.EDQUOT: "the disk quota is exhausted; free space or choose another --out",
                  errno.ENAMETOOLONG: "an output's name is too long for the file system; give the input a shorter name",
                  errno.EACCES: "permission denied; choose a folder you can write to as --out",
                  errno.EROFS: "the file system is read-only; choose another --out"}.get(error.errno)
        text = f"cannot write the outputs ({reason or (error.strerror or error)})"
        if reason is None:
            text += "; free space or choose another --out"
    elif isinstance(error, ValueError):
        text = str(error)
    else:
        text = f"failed unexpectedly ({type(error).__name__}: {error}); please report it with this photo"
    return text if text.startswith(str(path)) else f"{path}: {text}"


# What :func:`run_input` returns for an input that failed.
FAILED = object()


def run_input(path: Path, work, results: dict):
    """``work()`` for one input of a batch, its writes recorded: its value, or :data:`FAILED`
    after removing what it wrote, printing its one error line and recording it in
    ``results``. Ctrl-C removes the partial files too and goes on up."""
    from tqdm import tqdm

    with recording_writes() as written:
        try:
            return work()
        except KeyboardInterrupt:
            remove_written(written)  # the input in progress leaves nothing half done
            raise
        except Exception as error:  # one input's failure, whatever it is, never stops the others
            remove_written(written)
            text = error_text(error, path)
            tqdm.write(f"error: {one_line(text)}", file=sys.stderr)
            results[str(path)] = {"status": "failed", "error": text}
            return FAILED


@contextlib.contextmanager
def interrupt_exits():
    """Ctrl-C (SIGINT) and SIGTERM end a command with one line and the shell's exit codes
    (130 and 143), after the work in progress has removed its partial outputs."""
    def terminate(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        yield
    except KeyboardInterrupt:
        click.echo("interrupted: the outputs written so far are complete; run again to do the rest", err=True)
        sys.exit(130)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)

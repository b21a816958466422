"""Keeping third-party libraries quiet: what they print from C to file descriptors 1 and 2."""

from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def third_party_quiet(verbose: bool):
    """Silence what C libraries (TensorFlow Lite, absl, Blender) write to file descriptors 1
    and 2, unless ``verbose``; Python's own writes to ``sys.stderr`` are kept apart by
    flushing first, and our messages are written outside this block."""
    if verbose:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


@contextlib.contextmanager
def quiet_process(verbose: bool):
    """For a whole command: C libraries' writes to file descriptor 2 go nowhere, while
    Python's ``sys.stderr`` (our messages, progress bars) keeps the terminal.

    Needed because some libraries (mediapipe's TensorFlow Lite) log from their own threads
    at moments no narrower block can catch. Unless ``verbose``.
    """
    if verbose:
        yield
        return
    sys.stderr.flush()
    try:
        on_terminal = sys.stderr.fileno() == 2
    except (AttributeError, OSError, ValueError):
        on_terminal = False  # captured (a test runner): Python's writes do not reach fd 2 anyway
    terminal = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    previous = sys.stderr
    if on_terminal:
        sys.stderr = os.fdopen(terminal, "w", buffering=1, closefd=False)
    os.dup2(null, 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(terminal, 2)
        sys.stderr = previous
        os.close(terminal)
        os.close(null)

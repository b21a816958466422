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

"""Timing two or more ways of doing one thing in the same process, fairly.

    medians, results = alternating({"earlier": earlier, "new": new}, repeats=7)

Each function runs once to warm up, then ``repeats`` rounds run every function once, in the
order given, so that the machine's drift (another job, the CPU's clock) falls on all of
them alike. Returns each function's median seconds and its last result.
"""

from __future__ import annotations

import time

import numpy as np


def alternating(functions: dict, repeats: int) -> tuple[dict[str, float], dict[str, object]]:
    """``{name: function}`` -> ``({name: median seconds}, {name: last result})``."""
    for fn in functions.values():
        fn()
    times: dict[str, list[float]] = {name: [] for name in functions}
    results: dict[str, object] = {}
    for _ in range(repeats):
        for name, fn in functions.items():
            started = time.perf_counter()
            results[name] = fn()
            times[name].append(time.perf_counter() - started)
    return {name: float(np.median(values)) for name, values in times.items()}, results

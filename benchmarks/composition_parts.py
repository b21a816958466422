"""Benchmark of the composition's parts on a thread beside SNet (``relief.pipeline.composition_parts``).

The frame factor (the frame weight's CG and the smooth step) and the face canvas's features
read no height, only the mask and the canvases, so ``relief-predict`` works them out on a
thread of its own while SNet, the structure's stand and DNet run, and ``compose`` only
applies them. Three ways, in the same process, alternating:

- in compose: worked out by ``compose`` on the main thread, after the network (before stop 45;
  the runner's pool hands back a future that runs the task when it is read);
- after DNet: on DNet's thread, queued behind DNet (a pool of one thread; stop 45's first try);
- own thread: as ``relief-predict`` runs it now (a pool of two threads).

Photos and seconds as ``photo_ways.runner_ways`` times them: the example portrait at 1024 px,
2048 px and 12 MP, ``relief-predict``'s defaults, the seconds from the canvases to the end of
the composition (median of 5 alternating runs after a warm-up, 3 at 12 MP). Printed: the
ratios of the last way against the others, and whether the reliefs are identical.

    python benchmarks/composition_parts.py
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor

from photo_ways import runner_ways

from relief.export import ExportOptions
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig


class Deferred(Future):
    """A future that runs its task on the thread that reads it, when it reads it."""

    def __init__(self, function):
        super().__init__()
        self._function = function

    def result(self, timeout=None):
        if not self.done():
            self.set_result(self._function())
        return super().result(timeout)


class PartsInCompose:
    """The runner's pool, but the composition's parts run when ``compose`` reads them."""

    def __init__(self):
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="detail")

    def submit(self, function, *args, **kwargs) -> Future:
        if function.__name__ == "timed_parts":
            return Deferred(lambda: function(*args, **kwargs))
        return self._pool.submit(function, *args, **kwargs)

    def shutdown(self, wait=True, **kwargs):
        self._pool.shutdown(wait=wait, **kwargs)


def main() -> None:
    config = PredictConfig(export=ExportOptions(formats=("png",)))
    in_compose, after_dnet, own = PhotoRunner(config), PhotoRunner(config), PhotoRunner(config)
    in_compose._threads = PartsInCompose()
    after_dnet._threads = ThreadPoolExecutor(1, thread_name_prefix="detail")
    for label, medians, same in runner_ways({"in compose": in_compose, "after DNet": after_dnet, "own thread": own}):
        a, b, c = medians.values()
        print(f"{label}: canvases to composition, parts in compose {a:.3f} s, after DNet on its thread "
              f"{b:.3f} s, on their own thread {c:.3f} s; ratio {c / a:.2f} against in compose, {c / b:.2f} "
              f"against after DNet; reliefs identical: {same}", flush=True)


if __name__ == "__main__":
    main()

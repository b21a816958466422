"""Benchmark of DNet on a thread beside the canvases and SNet (``relief.pipeline.PhotoRunner.relief``).

DNet reads neither canvas, so it runs while the canvases' pose and face models (mostly on
one core) work, and then beside SNet and the structure's stand on the background, which do
not read it either (``predict_relief`` waits for it after them); the detail layer DNet's
output integrates to is computed on DNet's thread too. Four ways, in the same process,
alternating:

- in line: DNet after the canvases, inside ``predict_relief`` (the runner's thread pool
  replaced by one that runs each task at once; before stop 43);
- waited for: DNet beside the canvases, waited for before SNet (stop 43);
- beside SNet: waited for after SNet and the stand, its layer integrated after the wait
  (stop 44's first change);
- layer on its thread: as ``relief-predict`` runs it now.

(Since stop 45 the runner's pool also works out the composition's parts,
``benchmarks/composition_parts.py``: in line before SNet in the first way, on a thread of
their own in the others.)

Photos and seconds as ``photo_ways.runner_ways`` times them: the example portrait at 1024 px,
2048 px and 12 MP, ``relief-predict``'s defaults, the seconds from the canvases to the end of
the composition (median of 5 alternating runs after a warm-up, 3 at 12 MP). Printed: the
ratios of the last way against the others, and whether the reliefs are identical.

    python benchmarks/detail_thread.py
"""

from __future__ import annotations

import functools
from concurrent.futures import Future

from photo_ways import runner_ways

import relief.pipeline as pipeline
from relief.core.fusion import detail_layer, highpass
from relief.export import ExportOptions
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig, _structure_scale, run_network, working_copy


class InLine:
    """A thread pool that runs each task at once, in the caller's thread."""

    def submit(self, function, *args, **kwargs) -> Future:
        future = Future()
        future.set_result(function(*args, **kwargs))
        return future


class LayerAfterTheWait:
    """A :class:`relief.predict.DetailPass` whose layer is integrated when ``predict_relief``
    reads it, on its own thread, after the wait (as before stop 44's second change)."""

    def __init__(self, output, mask, structure_cols: int):
        self.output, self._mask, self._cols = output, mask, structure_cols

    @functools.cached_property
    def layer(self):
        return detail_layer(self.output, self._mask)

    @functools.cached_property
    def fine(self):
        return None if self.layer is None else highpass(self.layer, self.output.shape[1] / self._cols)


def output_only(rgb, mask, *, networks, structure_size=None):
    """:func:`relief.predict.detail_pass` that runs DNet alone on its thread (no layer)."""
    rgb, mask = working_copy(rgb, mask)
    scale = _structure_scale(mask, networks, structure_size)
    if networks.dnet is None or scale >= 1.0:
        return None
    output = run_network(networks.dnet, rgb, mask, device=networks.device)
    return LayerAfterTheWait(output, mask, max(1, round(mask.shape[1] * scale)))


class BesideSNet(PhotoRunner):
    """Stop 44's first change: DNet waited for after SNet, its layer integrated after the wait."""

    wait_first = False

    def relief(self, *args, **kwargs):
        real_predict, real_pass = pipeline.predict_relief, pipeline.detail_pass

        def waiting(*inner, detail=..., **named):
            if self.wait_first and isinstance(detail, Future):
                detail = detail.result()
            return real_predict(*inner, detail=detail, **named)

        pipeline.predict_relief, pipeline.detail_pass = waiting, output_only
        try:
            return super().relief(*args, **kwargs)
        finally:
            pipeline.predict_relief, pipeline.detail_pass = real_predict, real_pass


class WaitedFor(BesideSNet):
    """The runner of stop 43: DNet's thread waited for before ``predict_relief`` (SNet)."""

    wait_first = True


def main() -> None:
    config = PredictConfig(export=ExportOptions(formats=("png",)))
    in_line, waited, beside, now = PhotoRunner(config), WaitedFor(config), BesideSNet(config), PhotoRunner(config)
    in_line._threads = InLine()
    ways = {"in line": in_line, "waited for": waited, "beside SNet": beside, "layer on its thread": now}
    for label, medians, same in runner_ways(ways):
        a, b, c, d = medians.values()
        print(f"{label}: canvases to composition, DNet in line {a:.3f} s, waited for before SNet {b:.3f} s, "
              f"beside SNet {c:.3f} s, its layer on its thread {d:.3f} s; ratio {d / a:.2f} against in line, "
              f"{d / b:.2f} against waited for, {d / c:.2f} against beside SNet; reliefs identical: {same}",
              flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of the networks' memory layout at prediction: channels last against contiguous,
and the prediction's forward without concatenations against the layers' plain one.

``relief.predict.run_network`` gives the shipped SNet and DNet (``relief/models/default``)
their input in channels-last order, and ``relief.predict.load_networks`` puts their weights
in it (oneDNN's CPU convolutions work in that order, so each layer's input is not reordered).
The reference is the same networks in torch's default contiguous order, in the same
process: SNet at the structure size of a 1024 px portrait (327x384) and DNet at the photo's
own size (873x1024), random inputs; median of 9 alternating runs after a warm-up
(``benchmarks/alternating.py``), the ratio, and the largest difference of the outputs
against their range.

Then, both in channels-last order, the forward the networks run at prediction (eval mode
without gradients: each dense block writes its layers' channels into one buffer, and the
convolutions of concatenations are split by input channel, :mod:`relief.networks`) against
the layers' plain forward that training runs (forced with gradients on and the weights
frozen, so nothing is recorded): SNet as above, DNet at 873x1024 and at 1732x2309 (its 4 MP
cap, a 12 MP photo's); median of 9 alternating runs after a warm-up.

    python benchmarks/network_layout.py
"""

from __future__ import annotations

from pathlib import Path

import torch
from alternating import alternating

from relief.model import load_model

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "relief" / "models" / "default"


def compare(name: str, size: tuple[int, int], runs: dict) -> None:
    """Time two ways of running a network (``{label: function}``, the reference first; median
    of 9 alternating after a warm-up) and print them, their ratio and the largest difference
    of their outputs against the reference's range."""
    medians, outputs = alternating(runs, repeats=9)
    (first, reference), (second, other) = outputs.items()
    a, b = medians[first], medians[second]
    difference = float((other - reference).abs().max() / (reference.max() - reference.min()))
    print(f"{name} at {size[1]}x{size[0]}: {first} {a:.3f} s, {second} {b:.3f} s, ratio {b / a:.2f}; "
          f"largest difference {difference:.1e} of the output's range", flush=True)


def predicted(network, x: torch.Tensor) -> torch.Tensor:
    """The network's forward as relief.predict.run_network runs it (inference mode)."""
    with torch.inference_mode():
        return network(x)


def plain(network, x: torch.Tensor) -> torch.Tensor:
    """The network's plain forward, as training runs it (gradients on, its weights frozen)."""
    with torch.enable_grad():
        return network(x).detach()


def main() -> None:
    torch.manual_seed(0)
    for name, file, size in (("SNet", "snet-l2", (384, 327)), ("DNet", "dnet", (1024, 873))):
        last, _ = load_model(MODELS / f"{file}.safetensors")
        last.to(memory_format=torch.channels_last)  # as relief.predict.load_networks
        contiguous, _ = load_model(MODELS / f"{file}.safetensors")
        x = torch.rand((1, last.in_channels) + size)
        x_last = x.contiguous(memory_format=torch.channels_last)
        compare(name, size, {"contiguous": lambda: predicted(contiguous, x),
                                "channels last": lambda: predicted(last, x_last)})
    for name, file, size in (("SNet", "snet-l2", (384, 327)), ("DNet", "dnet", (1024, 873)),
                             ("DNet", "dnet", (2309, 1732))):
        network, _ = load_model(MODELS / f"{file}.safetensors")
        network.eval().requires_grad_(False).to(memory_format=torch.channels_last)
        x = torch.rand((1, network.in_channels) + size).contiguous(memory_format=torch.channels_last)
        compare(name, size, {"plain forward": lambda: plain(network, x),
                                "prediction forward": lambda: predicted(network, x)})


if __name__ == "__main__":
    main()

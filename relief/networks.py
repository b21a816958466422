"""SNet and DNet: DenseNet-like encoder-decoders from small named blocks (torch).

The network maps ``(B, 4, H, W)`` (the masked photo in [0, 1] and the mask) to
``(B, 1, H, W)``: a height in pixel units for SNet, a Laplacian-domain detail for DNet. A
variant with ``prior="dome"`` takes a fifth channel, the silhouette dome of the mask
(:func:`relief.core.dome_height`), and predicts a correction to it: its output is
``prior_scale * dome + head(...)``, with the head starting at zero, so an untrained network
already gives the dome baseline at the data's global scale and training can only start from
there (the dome beat the first model trained without it). A variant with ``canvas=True``
(and the dome) takes four more channels, the canvases of :mod:`relief.canvas` (face depth
and coverage, body depth and coverage): their weights in the stem and the head start at
zero, so an untrained one gives the dome exactly, and :func:`widen_to_canvas` turns a
trained dome network into a canvas one that gives that network's output until it is trained
further. ``canvas="face"`` or ``"body"`` takes the same four channels but reads only that
pair (the other is zeroed inside the network), for the ablation of issue 25. Any
``H, W`` works (odd sizes too): pooling rounds up and every upsampling goes to the exact
size of its skip connection.

Designed for the CPU first: a stride-2 stem puts every dense block at half resolution or
below, and the full resolution is touched only by the stem and the output head. Variants
are data (:data:`VARIANTS`), not subclasses.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

VARIANTS: dict[str, dict] = {
    # The structure network: dense blocks at 1/4, 1/8, 1/16 and 1/32 of the input size.
    "snet": dict(stem=16, entry=32, growth=14, down_layers=(3, 5, 6, 8), up_layers=(2, 3, 3), half=16,
                 compression=0.5),
    # The detail network: shallower and narrower; it sees local texture.
    "dnet": dict(stem=12, entry=24, growth=8, down_layers=(2, 3, 4), up_layers=(2, 2), half=12, compression=0.5),
    # A tiny variant for tests.
    "tiny": dict(stem=8, entry=8, growth=4, down_layers=(1, 2), up_layers=(1,), half=8, compression=0.5),
}
# SNet correcting the silhouette dome, at three capacities (the sweep of docs/training.md).
VARIANTS["snet-dome"] = dict(VARIANTS["snet"], prior="dome")
VARIANTS["snet-dome-s"] = dict(VARIANTS["snet-dome"], stem=12, entry=24, growth=10, down_layers=(2, 4, 4, 6))
# The larger one grows where it is cheap, at 1/8 to 1/32: wider blocks at 1/4 and 1/2 cost
# most of the time at 1024x1024 (growth 20 everywhere took 1.4 s there).
VARIANTS["snet-dome-l"] = dict(VARIANTS["snet-dome"], growth=16, down_layers=(3, 6, 10, 14), up_layers=(2, 4, 4))
VARIANTS["tiny-dome"] = dict(VARIANTS["tiny"], prior="dome")
# SNet conditioned on the face and body canvases (issue 25), on the dome's variants.
VARIANTS["snet-canvas"] = dict(VARIANTS["snet-dome"], canvas=True)
VARIANTS["snet-canvas-l"] = dict(VARIANTS["snet-dome-l"], canvas=True)
VARIANTS["tiny-canvas"] = dict(VARIANTS["tiny-dome"], canvas=True)
# One canvas only (the ablation's arms; the input stays the four channels, so the data,
# relief-eval and relief-predict treat them as any canvas network).
VARIANTS["snet-canvas-face"] = dict(VARIANTS["snet-dome"], canvas="face")
VARIANTS["snet-canvas-body"] = dict(VARIANTS["snet-dome"], canvas="body")
VARIANTS["tiny-canvas-face"] = dict(VARIANTS["tiny-dome"], canvas="face")
IN_CHANNELS = 4
# The canvas channels, in this order, after the dome.
CANVAS_CHANNELS = ("face_depth", "face_covered", "body_depth", "body_covered")
# What a variant's ``canvas`` reads of them: True (or "both"), "face" or "body".
CANVAS_READS = {True: (1, 1, 1, 1), "both": (1, 1, 1, 1), "face": (1, 1, 0, 0), "body": (0, 0, 1, 1)}
# The canvases' depth channels (pixels) are divided by this: a body is some tens of pixels
# deep at the training size.
CANVAS_INPUT_NORM = 64.0
PRIORS = ("dome",)
# The least-squares scale of the dome onto the targets over 50 photos of 10 v2 scenes
# (alpha 4; 10th-90th percentile per photo 1.2-2.1): where the prior scale starts.
DOME_SCALE = 1.54
# The dome's input channel is divided by this to put it near the photo's [0, 1] range
# (sqrt of a 64-pixel distance).
DOME_INPUT_NORM = 8.0


class DenseLayer(nn.Module):
    """BN-ReLU-Conv3x3 adding ``growth`` channels, concatenated to its input."""

    def __init__(self, channels: int, growth: int):
        super().__init__()
        self.norm = nn.BatchNorm2d(channels)
        self.conv = nn.Conv2d(channels, growth, 3, padding=1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([x, self.conv(F.relu(self.norm(x)))], dim=1)


class DenseBlock(nn.Sequential):
    """``layers`` dense layers; output channels ``channels + layers * growth``."""

    def __init__(self, channels: int, growth: int, layers: int):
        super().__init__(*(DenseLayer(channels + i * growth, growth) for i in range(layers)))
        self.out_channels = channels + layers * growth

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if _training(self):
            return super().forward(x)
        # At prediction each layer writes its new channels into one buffer of the block's
        # output and reads the channels before them as a view of it: a concatenation at every
        # layer copies all the earlier features again (DNet at 1024 px 0.86x the time,
        # benchmarks/network_layout.py). The same values as the layers' own forward.
        out = torch.empty((x.shape[0], self.out_channels, *x.shape[2:]), dtype=x.dtype, device=x.device,
                          memory_format=_memory_format(x))
        out[:, :x.shape[1]] = x
        for layer in self:
            channels = layer.norm.num_features
            out[:, channels:channels + layer.conv.out_channels] = layer.conv(F.relu(layer.norm(out[:, :channels])))
        return out


class Transition(nn.Sequential):
    """BN-ReLU-Conv1x1 compression and 2x2 average pooling (rounding odd sizes up)."""

    def __init__(self, channels: int, out_channels: int):
        super().__init__(nn.BatchNorm2d(channels), nn.ReLU(inplace=True),
                         nn.Conv2d(channels, out_channels, 1, bias=False),
                         nn.AvgPool2d(2, ceil_mode=True))


class UpStep(nn.Module):
    """Upsample to the skip's size, concatenate it, fuse with a 1x1 conv and a dense block."""

    def __init__(self, channels: int, skip_channels: int, growth: int, layers: int):
        super().__init__()
        width = max(growth * 2, (channels + skip_channels) // 2)
        self.fuse = nn.Sequential(nn.BatchNorm2d(channels + skip_channels), nn.ReLU(inplace=True),
                                  nn.Conv2d(channels + skip_channels, width, 1, bias=False))
        self.block = DenseBlock(width, growth, layers)
        self.out_channels = self.block.out_channels

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        if _training(self):
            return self.block(self.fuse(torch.cat([x, skip], dim=1)))
        norm, _, conv = self.fuse
        return self.block(_conv_of_concat(conv, [x, skip], norm=norm))


class ReliefNet(nn.Module):
    """The DenseNet-like encoder-decoder; build one with :func:`build_network`.

    Resolutions: a stride-2 stem (1/2), a stride-2 entry conv (1/4), dense blocks with
    transitions down to ``1/2^(len(down_layers)+1)``, dense up-steps back to 1/4, a light
    step at 1/2 that meets the stem's features, and a head at full resolution that meets the
    input. Skip connections join every encoder level to the decoder.
    """

    def __init__(self, *, stem: int, entry: int, growth: int, down_layers: tuple[int, ...],
                 up_layers: tuple[int, ...], half: int, compression: float, prior: str | None = None,
                 canvas: bool | str = False):
        super().__init__()
        if len(up_layers) != len(down_layers) - 1:
            raise ValueError("up_layers needs one entry per down level but the deepest")
        if prior is not None and prior not in PRIORS:
            raise ValueError(f"unknown prior {prior!r}; choose from {', '.join(PRIORS)}")
        if canvas and prior is None:
            raise ValueError("a canvas network corrects the dome: give prior='dome' with canvas=True")
        if canvas and canvas not in CANVAS_READS:
            raise ValueError(f"unknown canvas {canvas!r}; choose True, 'both', 'face' or 'body'")
        self.prior, self.canvas = prior, canvas
        self.in_channels = IN_CHANNELS + (prior is not None) + (len(CANVAS_CHANNELS) if canvas else 0)
        self.stem = _conv_bn_relu(self.in_channels, stem, stride=2)
        self.entry = _conv_bn_relu(stem, entry, stride=2)
        self.down = nn.ModuleList()
        self.transitions = nn.ModuleList()
        channels, skips = entry, []
        for index, layers in enumerate(down_layers):
            block = DenseBlock(channels, growth, layers)
            self.down.append(block)
            channels = block.out_channels
            if index < len(down_layers) - 1:
                skips.append(channels)
                out = int(channels * compression)
                self.transitions.append(Transition(channels, out))
                channels = out
        self.up = nn.ModuleList()
        for skip, layers in zip(reversed(skips), up_layers):
            step = UpStep(channels, skip, growth, layers)
            self.up.append(step)
            channels = step.out_channels
        self.reduce = nn.Sequential(
            nn.BatchNorm2d(channels), nn.ReLU(inplace=True), nn.Conv2d(channels, half, 1, bias=False)
        )
        self.at_half = _conv_bn_relu(half + stem, half)
        self.head = nn.Conv2d(half + self.in_channels, 1, 3, padding=1)
        if prior is not None:
            self.prior_scale = nn.Parameter(torch.tensor(DOME_SCALE))
            nn.init.zeros_(self.head.weight)
            nn.init.zeros_(self.head.bias)
        if canvas:
            with torch.no_grad():  # the canvases start with no say (see the module doc)
                self.stem[0].weight[:, IN_CHANNELS + 1:] = 0.0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, C, H, W)`` -> ``(B, 1, H, W)``; C is 4, or 5 with a prior (its raw dome last)."""
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"expected input (B, {self.in_channels}, H, W), got {tuple(x.shape)}")
        if self.prior is not None:
            dome = x[:, IN_CHANNELS:IN_CHANNELS + 1]
            parts = [x[:, :IN_CHANNELS], dome / DOME_INPUT_NORM]
            if self.canvas:
                c = x[:, IN_CHANNELS + 1:]
                norms = (CANVAS_INPUT_NORM, 1.0, CANVAS_INPUT_NORM, 1.0)
                reads = CANVAS_READS[self.canvas]
                parts += [c[:, i:i + 1] / norm * read for i, (norm, read) in enumerate(zip(norms, reads))]
            x = torch.cat(parts, dim=1)
        stem = self.stem(x)
        y = self.entry(stem)
        skips = []
        for index, block in enumerate(self.down):
            y = block(y)
            if index < len(self.transitions):
                skips.append(y)
                y = self.transitions[index](y)
        for step, skip in zip(self.up, reversed(skips)):
            y = step(y, skip)
        y = F.interpolate(self.reduce(y), size=stem.shape[-2:], mode="bilinear", align_corners=False)
        if _training(self):
            y = self.at_half(torch.cat([y, stem], dim=1))
            y = F.interpolate(y, size=x.shape[-2:], mode="bilinear", align_corners=False)
            out = self.head(torch.cat([y, x], dim=1))
        else:  # the same without the concatenations (the head's is at full resolution)
            conv, norm, relu = self.at_half
            y = relu(norm(_conv_of_concat(conv, [y, stem])))
            y = F.interpolate(y, size=x.shape[-2:], mode="bilinear", align_corners=False)
            out = _conv_of_concat(self.head, [y, x])
        return out + self.prior_scale * dome if self.prior is not None else out


def _training(module: nn.Module) -> bool:
    """Whether ``module`` runs for training (batch statistics or gradients): the layers' plain
    forward, which autograd follows; otherwise the prediction's, without concatenations."""
    return module.training or torch.is_grad_enabled()


def _memory_format(x: torch.Tensor) -> torch.memory_format:
    return torch.channels_last if x.is_contiguous(memory_format=torch.channels_last) else torch.contiguous_format


def _conv_of_concat(conv: nn.Conv2d, parts: list[torch.Tensor], norm: nn.BatchNorm2d | None = None) -> torch.Tensor:
    """``conv(torch.cat(parts, 1))``, or ``conv(relu(norm(torch.cat(parts, 1))))`` with a
    ``norm``, as the sum of each part's convolution with its slice of the input channels:
    the same values without the concatenation's copy (in eval mode only: the norm's running
    statistics). ``(B, C_k, H, W)`` parts -> ``(B, conv.out_channels, H', W')``."""
    out, start = None, 0
    for part in parts:
        stop = start + part.shape[1]
        if norm is not None:
            part = F.relu(F.batch_norm(part, norm.running_mean[start:stop], norm.running_var[start:stop],
                                       norm.weight[start:stop], norm.bias[start:stop], False, 0.0, norm.eps))
        y = F.conv2d(part, conv.weight[:, start:stop], conv.bias if out is None else None, conv.stride,
                     conv.padding, conv.dilation, conv.groups)
        out = y if out is None else out.add_(y)
        start = stop
    return out


def _conv_bn_relu(channels: int, out_channels: int, *, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(channels, out_channels, 3, stride=stride, padding=1, bias=False),
                         nn.BatchNorm2d(out_channels), nn.ReLU(inplace=True))


def build_network(variant: str | dict) -> ReliefNet:
    """A network from a variant name in :data:`VARIANTS` or a dict of the same keys."""
    if isinstance(variant, str) and variant not in VARIANTS:
        raise ValueError(f"unknown network variant {variant!r}; choose from {', '.join(VARIANTS)}")
    spec = VARIANTS[variant] if isinstance(variant, str) else variant
    return ReliefNet(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec.items()})


def network_input(photo: torch.Tensor, mask: torch.Tensor, dome: torch.Tensor | None = None,
                  canvas: torch.Tensor | None = None) -> torch.Tensor:
    """``(B, 3, H, W)`` photo in [0, 1], ``(B, 1, H, W)`` mask and, for a network with a prior,
    the ``(B, 1, H, W)`` dome of the mask, and for a canvas network the ``(B, 4, H, W)``
    canvases (:data:`CANVAS_CHANNELS`, depths in pixels) -> the ``(B, 4, 5 or 9, H, W)`` input."""
    parts = [photo * mask, mask] + ([dome] if dome is not None else []) + ([canvas] if canvas is not None else [])
    return torch.cat(parts, dim=1)


def needs_canvas(network) -> bool:
    """Whether ``network`` (maybe wrapped in DDP) takes the canvas channels."""
    return bool(getattr(getattr(network, "module", network), "canvas", False))


def widen_to_canvas(dome_state: dict, variant: str | dict) -> "ReliefNet":
    """A canvas network (``variant``) holding a dome network's weights (``dome_state``, of
    the same variant but the canvas), its canvas weights at zero: it gives the dome
    network's output exactly, whatever the canvases, until it is trained."""
    network = build_network(variant)
    if not network.canvas:
        raise ValueError("widen_to_canvas needs a variant with canvas=True")
    state = network.state_dict()
    for name, value in dome_state.items():
        if name not in state:
            raise ValueError(f"the dome network's {name} has no place in the canvas variant")
        target = state[name]
        if target.shape == value.shape:
            state[name] = value.clone()
        elif target.dim() == 4 and target.shape[0] == value.shape[0] and target.shape[2:] == value.shape[2:]:
            # The stem and the head: the dome network's input channels first, the canvases' at zero.
            # (Both take the input's channels last, so the leading ones are the dome network's.)
            widened = torch.zeros_like(target)
            widened[:, :value.shape[1]] = value
            state[name] = widened
        else:
            raise ValueError(f"{name}: shape {tuple(value.shape)} does not widen to {tuple(target.shape)}")
    network.load_state_dict(state)
    return network


def needs_dome(network) -> bool:
    """Whether ``network`` (a :class:`ReliefNet`, maybe wrapped in DDP) takes the dome channel."""
    return getattr(getattr(network, "module", network), "prior", None) == "dome"

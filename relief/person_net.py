"""The person network: instance masks refined from the detectors' persons.

A small U-Net trained on the rendered data (``python -m train.person_net``), whose exact
instance masks the detectors cannot match. Its input is the photo and what the detectors
of :class:`relief.persons.PersonSegmenter` found: their person probability and the edges
between their persons. It predicts, in the manner of Panoptic-DeepLab (Cheng et al. 2020),
three maps at its input's size:

- person: the logit of "this pixel shows a person";
- centre: a heat map of the persons' centres (a Gaussian of ``CENTRE_SIGMA`` pixels);
- offset: for each person pixel, the vector to its person's centre, in pixels / ``OFFSET_UNIT``.

Persons are then the centre peaks, and each person pixel goes to the peak nearest to the
centre it points at (:func:`group`).

Model files: ``person-net.safetensors`` + ``person-net.json`` (format name and version,
the network's widths, the weights' SHA-256, the training record). No pickle is loaded.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

FORMAT_NAME = "photo2relief-person-net"
FORMAT_VERSION = 1
IN_CHANNELS = 5  # RGB, detector probability, detector person edges
WIDTHS = (16, 24, 40, 64, 96)
CENTRE_SIGMA = 5.0  # pixels at the network's side
OFFSET_UNIT = 32.0
PEAK_THRESHOLD = 0.2
PEAK_WINDOW = 9
MAX_PERSONS = 16


def _block(channels: int, out_channels: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(channels, out_channels, 3, stride, 1, bias=False), nn.BatchNorm2d(out_channels),
                         nn.ReLU(inplace=True), nn.Conv2d(out_channels, out_channels, 3, 1, 1, bias=False),
                         nn.BatchNorm2d(out_channels), nn.ReLU(inplace=True))


class PersonNet(nn.Module):
    """``(B, 5, H, W)`` (H, W multiples of 32) -> ``(B, 4, H, W)``: person logit, centre
    logit, offset x, offset y. The encoder halves the size five times (the first step is a
    stride-2 stem); the decoder doubles it back with skips, and a last step at full size
    sees the input again so that outlines follow the photo's edges."""

    def __init__(self, widths: tuple[int, ...] = WIDTHS):
        super().__init__()
        self.widths = tuple(widths)
        self.down = nn.ModuleList()
        channels = IN_CHANNELS
        for width in widths:
            self.down.append(_block(channels, width, stride=2))
            channels = width
        self.up = nn.ModuleList()
        for width in reversed(widths[:-1]):
            self.up.append(_block(channels + width, width))
            channels = width
        self.full = nn.Sequential(nn.Conv2d(channels + IN_CHANNELS, 16, 3, 1, 1, bias=False), nn.BatchNorm2d(16),
                                  nn.ReLU(inplace=True))
        self.head = nn.Conv2d(16, 4, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips, y = [], x
        for step in self.down:
            y = step(y)
            skips.append(y)
        for step, skip in zip(self.up, reversed(skips[:-1])):
            y = step(torch.cat([F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False), skip], 1))
        y = F.interpolate(y, size=x.shape[-2:], mode="bilinear", align_corners=False)
        return self.head(self.full(torch.cat([y, x], 1)))


def person_edges(ids: np.ndarray) -> np.ndarray:
    """``(..., H, W)`` instance ids -> float32 1 where two different persons touch (4-neighbours)."""
    edges = np.zeros(ids.shape, np.float32)
    horizontal = (ids[..., :, 1:] != ids[..., :, :-1]) & (ids[..., :, 1:] > 0) & (ids[..., :, :-1] > 0)
    vertical = (ids[..., 1:, :] != ids[..., :-1, :]) & (ids[..., 1:, :] > 0) & (ids[..., :-1, :] > 0)
    edges[..., :, 1:][horizontal] = 1
    edges[..., :, :-1][horizontal] = 1
    edges[..., 1:, :][vertical] = 1
    edges[..., :-1, :][vertical] = 1
    return edges


def network_input(rgb: np.ndarray, prior: np.ndarray, prior_ids: np.ndarray) -> torch.Tensor:
    """``rgb (B, H, W, 3)`` uint8, ``prior (B, H, W)`` uint8 (probability x255), ``prior_ids
    (B, H, W)`` uint8 -> ``(B, 5, H, W)`` float32: RGB centred on 0, probability, edges."""
    photo = torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float() / 255 - 0.5
    probability = torch.from_numpy(np.ascontiguousarray(prior)).float()[:, None] / 255
    edges = torch.from_numpy(person_edges(prior_ids))[:, None]
    return torch.cat([photo, probability, edges], 1)


def group(output: torch.Tensor, *, min_pixels: int = 8) -> np.ndarray:
    """One image's ``(4, H, W)`` output -> ``(H, W)`` uint8 ids (0 background, 1..n in the
    order of the centre peaks' strength; :func:`relief.persons.number` renumbers them)."""
    person = output[0] > 0
    heat = torch.sigmoid(output[1])
    pooled = F.max_pool2d(heat[None, None], PEAK_WINDOW, 1, PEAK_WINDOW // 2)[0, 0]
    peaks = torch.nonzero((heat == pooled) & (heat > PEAK_THRESHOLD))
    if not len(peaks) or not person.any():
        return np.zeros(person.shape, np.uint8)
    order = heat[peaks[:, 0], peaks[:, 1]].argsort(descending=True)[:MAX_PERSONS]
    peaks = peaks[order].float()  # (n, 2) rows, cols
    rows, cols = torch.nonzero(person, as_tuple=True)
    pointed = torch.stack([rows + output[3, rows, cols] * OFFSET_UNIT, cols + output[2, rows, cols] * OFFSET_UNIT], 1)
    nearest = torch.cdist(pointed, peaks).argmin(1)
    ids = np.zeros(person.shape, np.uint8)
    ids[rows.numpy(), cols.numpy()] = nearest.numpy().astype(np.uint8) + 1
    counts = np.bincount(ids.ravel(), minlength=len(peaks) + 1)
    ids[counts[ids] < min_pixels] = 0
    return ids


def save(path: str | Path, network: PersonNet, info: dict) -> None:
    """Weights (safetensors) then the JSON description, each atomically."""
    from safetensors.torch import save_file

    from relief.atomic import atomic_path, sha256_of

    weights = Path(path).with_suffix(".safetensors")
    with atomic_path(weights) as tmp:
        save_file({k: v.detach().contiguous() for k, v in network.state_dict().items()}, str(tmp))
    record = {**info, "format": FORMAT_NAME, "version": FORMAT_VERSION, "widths": list(network.widths),
              "weights_sha256": sha256_of(weights)}
    with atomic_path(weights.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True))


def load(path: str | Path) -> tuple[PersonNet, dict]:
    """The network in eval mode and its description; ``ValueError`` naming the file if the
    files are missing or of another kind."""
    from safetensors.torch import load_file

    weights = Path(path).with_suffix(".safetensors")
    description = weights.with_suffix(".json")
    for needed in (weights, description):
        if not needed.is_file():
            raise ValueError(f"{needed}: person network file missing; train one with `python -m train.person_net` "
                             "(a model is a .safetensors file with its .json beside it)")
    info = json.loads(description.read_text())
    if info.get("format") != FORMAT_NAME or info.get("version", 0) > FORMAT_VERSION:
        raise ValueError(f"{description}: not a {FORMAT_NAME} description (version {FORMAT_VERSION} or older)")
    network = PersonNet(tuple(info["widths"]))
    network.load_state_dict(load_file(str(weights)))
    return network.eval(), info


def instances(network: PersonNet, rgb: np.ndarray, probability: np.ndarray, ids: np.ndarray,
              side: int = 256) -> np.ndarray:
    """The network's persons for one photo.

    Args:
        network: a loaded :class:`PersonNet`.
        rgb: ``(H, W, 3)`` float RGB in [0, 1].
        probability: ``(h, w)`` float32, the detectors' person probability (any size of the
            photo's aspect, as :meth:`relief.persons.PersonSegmenter.detect` gives it).
        ids: ``(h, w)`` uint8, the detectors' persons on the same grid.
        side: the long side the network runs at, pixels.
    Returns:
        ``(H, W)`` uint8 ids (0 background), not yet numbered left to right. The outline is
        the network's person logit resized to the photo; ids inside come from the grouping.
    """
    import cv2

    rows, cols = rgb.shape[:2]
    factor = side / max(rows, cols)
    size = (max(1, round(cols * factor)), max(1, round(rows * factor)))
    padded = (-(-size[1] // 32) * 32, -(-size[0] // 32) * 32)
    photo = cv2.resize(np.clip(np.rint(rgb * 255), 0, 255).astype(np.uint8), size, interpolation=cv2.INTER_AREA)
    prior = cv2.resize(np.clip(np.rint(probability * 255), 0, 255).astype(np.uint8), size, interpolation=cv2.INTER_AREA)
    prior_ids = cv2.resize(ids, size, interpolation=cv2.INTER_NEAREST)
    pad = ((0, padded[0] - size[1]), (0, padded[1] - size[0]))
    photo = np.pad(photo, (*pad, (0, 0)), mode="edge")
    prior, prior_ids = np.pad(prior, pad), np.pad(prior_ids, pad)
    with torch.no_grad():
        output = network(network_input(photo[None], prior[None], prior_ids[None]))[0]
    output = output[:, :size[1], :size[0]]
    grouped = group(output)
    logit = cv2.resize(output[0].numpy(), (cols, rows), interpolation=cv2.INTER_LINEAR)
    full = cv2.resize(grouped, (cols, rows), interpolation=cv2.INTER_NEAREST)
    return np.where(logit > 0, full, 0).astype(np.uint8)

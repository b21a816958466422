"""Photographs to reliefs with the trained networks (the library side of ``relief-predict``).

For each photo: its person mask (sidecar, alpha or automatic), SNet on the photo resized to
the structure resolution, and, when the photo is larger, DNet at the photo's resolution
fused in with :func:`relief.core.fuse_scales`; the background is set flat at zero and the
relief exported like ``relief-from-depth``'s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from relief.core import fuse_scales, upsample_height
from relief.export import ExportOptions, ExportReport, export_relief
from relief.io import write_grey_png
from relief.masks import PersonSegmenter, choose_mask
from relief.model import DEFAULT_MODEL_DIR, load_model, style_path
from relief.networks import network_input
from relief.photos import read_photo

# Training crops show people at about 60% of the frame's height; photos of people usually
# show them larger, so SNet runs at 1.5x the resolution it was trained at.
STRUCTURE_FACTOR = 1.5


@dataclass(frozen=True)
class PredictConfig:
    """Every setting of one ``relief-predict`` run; saved as ``relief-predict.json``.

    Attributes:
        style: ``l2``, ``l1`` or ``normal``: which SNet of the model folder.
        model: an SNet model file instead of the shipped one for ``style``.
        detail_model: a DNet model file; default: ``dnet`` beside the SNet file, if present.
        structure_size: SNet's long side in pixels; default 1.5x the model's training size.
        detail_weight: how much of DNet's detail the fusion adds.
        mask_dir: a folder of masks kept apart from the photos.
        device: ``cpu`` or ``cuda``.
        export: the output formats and physical size.
    """

    style: str = "l2"
    model: str | None = None
    detail_model: str | None = None
    structure_size: int | None = None
    detail_weight: float = 1.0
    mask_dir: str | None = None
    device: str = "cpu"
    export: ExportOptions = field(default_factory=ExportOptions)


@dataclass
class PhotoResult:
    """What became of one photo."""

    photo: str
    mask_source: str = ""
    size: tuple[int, int] = (0, 0)
    structure_size: tuple[int, int] = (0, 0)
    used_detail: bool = False
    seconds: dict = field(default_factory=dict)
    export: ExportReport | None = None
    mask_file: str = ""


class Predictor:
    """Loads the networks once; :meth:`predict` per photo."""

    def __init__(self, config: PredictConfig):
        import torch

        self.torch = torch
        self.config = config
        snet_path = Path(config.model) if config.model else style_path(config.style)
        self.snet, self.snet_info = load_model(snet_path, device=config.device)
        detail = Path(config.detail_model) if config.detail_model else snet_path.with_name("dnet.safetensors")
        self.dnet, self.dnet_info = (load_model(detail, device=config.device) if detail.exists() else (None, None))
        self.structure_size = config.structure_size or int(round(self.snet_info["trained_resolution"] * STRUCTURE_FACTOR))
        self._segmenter = None
        self.model_id = {"snet": str(snet_path), "snet_stage": self.snet_info.get("stage"),
                         "dnet": str(detail) if self.dnet is not None else None,
                         "default": snet_path.resolve().parent == DEFAULT_MODEL_DIR.resolve()}

    def segmenter(self) -> PersonSegmenter:
        if self._segmenter is None:
            self._segmenter = PersonSegmenter()
        return self._segmenter

    def predict(self, photo_path: Path, out_dir: Path) -> PhotoResult:
        """Relief of one photo, written to ``out_dir``; InputError for a bad photo or mask."""
        result = PhotoResult(photo=str(photo_path))
        started = time.perf_counter()
        photo = read_photo(photo_path)
        result.seconds["read"] = time.perf_counter() - started
        rows, cols = photo.rgb.shape[:2]
        result.size = (cols, rows)

        started = time.perf_counter()
        mask, result.mask_source = choose_mask(photo_path, photo.rgb, photo.alpha,
                                               mask_dir=Path(self.config.mask_dir) if self.config.mask_dir else None,
                                               segmenter_factory=self.segmenter)
        result.mask_file = str(out_dir / f"{photo_path.stem}.mask.png")
        write_grey_png(result.mask_file, mask.astype(np.float32))
        result.seconds["mask"] = time.perf_counter() - started

        started = time.perf_counter()
        scale = min(1.0, self.structure_size / max(rows, cols))
        small = (max(1, round(cols * scale)), max(1, round(rows * scale)))
        result.structure_size = small
        rgb_small = _resize(photo.rgb, small)
        mask_small = _resize(mask.astype(np.float32), small) > 0.5
        structure = self.run_network(self.snet, rgb_small, mask_small)
        detail = None
        if scale < 1.0 and self.dnet is not None:
            detail = self.run_network(self.dnet, photo.rgb, mask)
            result.used_detail = True
        result.seconds["network"] = time.perf_counter() - started

        started = time.perf_counter()
        if detail is not None:
            height = fuse_scales(structure, detail, mask=mask, detail_weight=self.config.detail_weight)
        elif scale < 1.0:
            height = upsample_height(structure, (rows, cols))
        else:
            height = structure.astype(np.float64)
        relief = flatten_background(height, mask)
        result.seconds["fusion"] = time.perf_counter() - started

        started = time.perf_counter()
        result.export = export_relief(relief, out_dir, photo_path.stem, self.config.export)
        result.seconds["export"] = time.perf_counter() - started
        return result

    def run_network(self, network, rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """One network on ``(H, W, 3)`` RGB in [0, 1] and an ``(H, W)`` mask -> ``(H, W)`` float64."""
        torch = self.torch
        m = torch.from_numpy(mask.astype(np.float32))[None, None]
        x = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1)))[None]
        with torch.no_grad():
            out = network(network_input(x, m).to(self.config.device))
        return out[0, 0].double().cpu().numpy()


def flatten_background(height: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Set the background to 0 and the subject's outline to about 0, the relief standing on it.

    The network's height has a free offset; the median over the subject's outermost pixels
    becomes the zero level, and the subject is clipped at it.
    """
    from scipy.ndimage import binary_erosion

    if not mask.any():
        return np.zeros_like(height)
    outline = mask & ~binary_erosion(mask)
    level = np.median(height[outline]) if outline.any() else height[mask].min()
    return np.where(mask, np.clip(height - level, 0.0, None), 0.0)


def _resize(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize a float image (``(H, W)`` or ``(H, W, 3)``) to ``size`` = (width, height)."""
    if image.shape[1::-1] == tuple(size):
        return image.astype(np.float32)
    if image.ndim == 2:
        return np.asarray(Image.fromarray(image.astype(np.float32), mode="F").resize(size, Image.Resampling.BILINEAR))
    channels = [np.asarray(Image.fromarray(image[..., c].astype(np.float32), mode="F").resize(size, Image.Resampling.LANCZOS))
                for c in range(image.shape[2])]
    return np.clip(np.stack(channels, axis=-1), 0.0, 1.0).astype(np.float32)

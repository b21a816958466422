"""Photographs to reliefs with the trained networks: arrays in, arrays out (the library API).

:func:`predict_relief` turns a photo and its person mask into a relief height field: SNet on
the photo resized to the structure resolution and, when the photo is larger, DNet at the
photo's resolution fused in with :func:`relief.core.fuse_scales`; the relief stands on a
flat background at zero (:func:`relief.core.stand_on_background`). ``relief-predict``,
``relief-eval`` and the benchmarks all call it, so they score and time exactly the same
computation. Reading and writing files is theirs, not this
module's.
"""

from __future__ import annotations

import time
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relief.core import detector_map, dome_height, network_inputs, shrink_area, stand_on_background, upsample_height
from relief.core.fusion import detail_layer, highpass
from relief.core.paste import paste_person
from relief.export import ExportOptions
from relief.model import DEFAULT_MODEL_DIR, STYLES, ModelError, load_model, style_path
from relief.networks import CANVAS_CHANNELS, needs_canvas, needs_dome, network_input
from relief.person_crops import PersonCrop, plan_crops
from relief.settings import check, setting

# The fixed rule, for models that do not record their data's person sizes: SNet at 1.5x the
# resolution it was trained at.
STRUCTURE_FACTOR = 1.5
# SNet's long side never exceeds this (1.0 s at 1024x1024 on 2 cores).
MAX_STRUCTURE_SIDE = 1024


@dataclass(frozen=True)
class PredictConfig:
    """Every setting of one ``relief-predict`` run; saved as ``relief-predict.json``.

    Each field but ``device`` and ``export`` describes itself (:mod:`relief.settings`).

    Attributes:
        style: ``l2``, ``l1`` or ``normal``: which SNet of the model folder.
        model: an SNet model file instead of the shipped one for ``style``.
        detail_model: a DNet model file; default: ``dnet`` beside the SNet file, if present.
        structure_size: SNet's long side in pixels; default: from the persons' height in the
            photo (:func:`structure_side`).
        detail_weight: how much of DNet's detail the fusion adds.
        mask_dir: a folder of masks kept apart from the photos.
        persons: keep only these person ids of the instance mask (None: everyone).
        mask_only: write the masks and stop (no network runs).
        frame_edges, frame_fade, face_emphasis, head_share, face_depth, scale_percentile: the
            composition
            (:func:`relief.pipeline.compose`).
        body_volume: the body canvas's share of the broad shapes (:func:`predict_relief`).
        mirror: SNet on the photo and its mirror image, averaged (:func:`run_network`).
        one_pass: no persons' own structure passes (:mod:`relief.person_crops`).
        device: ``cpu`` or ``cuda``.
        export: the output formats and physical size.
    """

    style: str = setting("l2", kind="choice", choices=STYLES, help="Which structure model: L2, L1 or normal loss.")
    model: str | None = setting(None, kind="path", optional=True, web=False,
                                help="Another SNet model file (.safetensors with its .json beside it).")
    detail_model: str | None = setting(None, kind="path", optional=True, web=False, help="Another DNet model file.")
    structure_size: int | None = setting(None, kind="int", unit="px", low=32, high=4096, optional=True, web=False,
                                         default_text="1.5x the model's training size, more for persons smaller than "
                                                      "its training persons, at most 1024",
                                         help="SNet's long side (a smaller photo runs at its own size).")
    detail_weight: float = setting(1.0, kind="float", low=0, high=4, web=False,
                                   help="How much detail DNet adds above the structure resolution.")
    mask_dir: str | None = setting(None, kind="path", folder=True, optional=True, web=False,
                                   help="Folder of masks named <stem>.mask.png or <stem>.png.")
    persons: tuple[int, ...] | None = setting(None, kind="ids", low=1, high=255, optional=True, web=False,
                                              help="Keep only these persons, by the ids of <stem>.instances.png "
                                                   "(1 = leftmost), e.g. 1,3.")
    mask_only: bool = setting(False, kind="flag", web=False,
                              help="Write the masks (<stem>.mask.png, <stem>.instances.png) and the JSON, no relief: "
                                   "to correct a mask and rerun with it as a sidecar.")
    frame_edges: str = setting("sink", kind="choice", choices=("sink", "keep"), label="Persons cut by the frame",
                               help="sink: a person cut by the photo's border sinks into the base there, as a carved "
                                    "bust does; keep: as predicted (the height may ramp up to the border).")
    frame_fade: float = setting(0.02, kind="float", low=0, high=0.5, label="Fade at the frame",
                                help="With --frame-edges sink, how far from the border the person fades into the base, "
                                     "as a share of the photo's long side.")
    face_emphasis: float = setting(0.3, kind="float", low=0, high=3, label="Face emphasis",
                                   help="Heads get this much more of the depth around each face the face detector "
                                        "finds (0.3: 30% more at the face's centre); 0: none.")
    head_share: float = setting(0.6, kind="float", low=0, high=0.95, label="Head height",
                                help="Each head stands at least this share of its person's height (its face's median "
                                     "height against the person's 95th percentile), its face emphasis raised as far "
                                     "as needed; 0: no floor.")
    face_depth: float = setting(0.3, kind="float", low=0, high=3, label="Face depth",
                                help="Each face's own depth (nose, eye sockets, lips, chin), from a face mesh fitted "
                                     "to the photo, added to the relief: its highest point this share of the "
                                     "relief's depth; 0: none.")
    body_volume: float = setting(0.0, kind="float", low=0, high=1, label="Body volume", web=False,
                                 help="How much of the persons' broad shape (torso, limbs) comes from a body fitted "
                                      "to the photo's pose instead of the network: 1 wholly, 0 none; faces and "
                                      "details stay the network's. Rounds flat torsos; less accurate on renders.")
    mirror: bool = setting(True, kind="flag", web=False,
                           help="SNet's structure averaged over the photo and its mirror image (one batch of two): "
                                "0.2 degrees nearer the true shape on rendered scenes, SNet's time twice; "
                                "--no-mirror runs it once.")
    one_pass: bool = setting(False, kind="flag", web=False,
                             help="SNet once over the whole photo: no pass of their own for persons far smaller than "
                                  "its training persons (a street, a wide group).")
    scale_percentile: float = setting(99.0, kind="float", low=0, high=100, label="Scale from",
                                      help="The relief's depth is set by this percentile of the persons' heights, the "
                                           "few higher points compressed; 0: by the highest point (one spike then "
                                           "flattens everything else).")
    device: str = "cpu"
    export: ExportOptions = field(default_factory=ExportOptions)

    def __post_init__(self):
        check(self)


# The PredictConfig fields the composition reads (relief.pipeline.compose; the web app
# passes them to its worker).
COMPOSITION_SETTINGS = ("frame_edges", "frame_fade", "face_emphasis", "head_share", "face_depth", "scale_percentile")


@dataclass
class Networks:
    """The loaded SNet (and DNet, if any) with their model descriptions."""

    snet: object
    snet_info: dict
    dnet: object | None
    dnet_info: dict | None
    device: str
    model_id: dict


def structure_side(mask: np.ndarray, info: dict) -> int:
    """SNet's long side for a photo: at least the fixed rule, more when the persons are small.

    The fixed rule is :data:`STRUCTURE_FACTOR` times the training resolution ``R``
    (``info["trained_resolution"]``). The model also records how tall its training persons
    were (``info["person_height_fraction"]``: the union mask's bounding box over the frame's
    height, percentiles); when the photo's persons span less than the 10th percentile ``lo``
    of that, SNet runs large enough for them to be ``R * lo`` pixels tall, the smallest size
    it saw often, if that is above the fixed rule (a street, a wide group). Never above the
    photo's own size or :data:`MAX_STRUCTURE_SIDE`.

    Matching the persons' height alone (a photo framed like a training view at ``R``) was
    measured against the fixed rule on held-out photos rendered at 512 and 1024 px: better on
    head-and-shoulders views, worse on full-body ones and overall (docs/training.md), so it
    only ever enlarges.

    Args:
        mask: ``(H, W)`` bool, the persons.
        info: SNet's model description.
    """
    rows, cols = mask.shape
    side = int(round(info["trained_resolution"] * STRUCTURE_FACTOR))
    fractions = info.get("person_height_fraction")
    p = person_height_fraction(mask)
    if fractions and p is not None and p < fractions["p10"]:
        side = max(side, int(round(max(rows, cols) * info["trained_resolution"] / rows * fractions["p10"] / p)))
    return max(16, min(side, max(rows, cols), MAX_STRUCTURE_SIDE))


def person_height_fraction(mask: np.ndarray) -> float | None:
    """The persons' height over the frame's: the ``(H, W)`` mask's bounding box rows / H (None if empty).

    The one measure of person size, for the training views (recorded with each model) and
    for the photos :func:`structure_side` sizes.
    """
    extent = np.flatnonzero(np.asarray(mask, dtype=bool).any(axis=1))
    return (extent[-1] - extent[0] + 1) / mask.shape[0] if extent.size else None


def load_networks(*, style: str = "l2", model: str | Path | None = None, detail_model: str | Path | None = None,
                  device: str = "cpu") -> Networks:
    """Load SNet (the shipped one of ``style``, or ``model``) and DNet (``detail_model``, or
    ``dnet`` beside the SNet file when present); :class:`relief.model.ModelError` if one is bad."""
    snet_path = Path(model) if model else style_path(style)
    snet, snet_info = load_model(snet_path, device=device)
    if snet_info.get("stage") == "dnet":
        raise ModelError(f"{snet_path}: is a detail network (DNet), not a structure network; give it as --detail-model "
                         "and an SNet file as --model")
    detail = Path(detail_model) if detail_model else snet_path.with_name("dnet.safetensors")
    dnet, dnet_info = load_model(detail, device=device) if detail_model or detail.exists() else (None, None)
    if dnet_info is not None and dnet_info.get("stage") != "dnet":
        raise ModelError(f"{detail}: is a structure network (stage {dnet_info.get('stage')}), not a detail network; "
                         "give it as --model and a DNet file (dnet.safetensors) as --detail-model")
    import torch

    for network in (snet, dnet):
        if network is not None:  # the order run_network gives their input in
            network.to(memory_format=torch.channels_last)
    model_id = {"snet": str(snet_path), "snet_stage": snet_info.get("stage"),
                "dnet": str(detail) if dnet is not None else None,
                "default": snet_path.resolve().parent == DEFAULT_MODEL_DIR.resolve()}
    return Networks(snet, snet_info, dnet, dnet_info, device, model_id)


@dataclass
class Prediction:
    """A relief predicted from one photo.

    Attributes:
        height: ``(H, W)`` float64 relief in pixel units of the photo; 0 outside the mask
            (with ``full_size=False``, at DNet's working size and in its pixel units).
        structure_size: ``(width, height)`` at which SNet ran.
        used_detail: whether DNet's detail was fused in.
        seconds: wall time of the ``network`` and ``fusion`` steps.
        body_volume_added: whether the body canvas gave the broad shapes (``body_volume``).
        person_crops: the persons given a structure pass of their own
            (:mod:`relief.person_crops`): ``{"person", "box", "size", "zoom"}`` each, the box
            in the pixels DNet worked on.
    """

    height: np.ndarray
    structure_size: tuple[int, int]
    used_detail: bool
    seconds: dict
    body_volume_added: bool = False
    person_crops: list = field(default_factory=list)
    mask: np.ndarray | None = None  # the persons at the height's size


@dataclass
class DetailPass:
    """DNet's share of a relief, all of it computed from DNet's output and the working mask,
    so that it can be computed on DNet's thread (:func:`detail_pass`).

    Attributes:
        output: ``(h, w)`` DNet's output on the working copy (the detail layer's Laplacian).
        layer: ``(h, w)`` its integrated detail height (:func:`relief.core.fusion.detail_layer`),
            or None for an empty mask.
        fine: what of ``layer`` the structure's grid cannot hold (``highpass`` at the scale
            between the two), or None.
    """

    output: np.ndarray
    layer: np.ndarray | None
    fine: np.ndarray | None


def _detail_of(output: np.ndarray, mask: np.ndarray, structure_cols: int) -> DetailPass:
    """The :class:`DetailPass` of DNet's ``output`` on the working ``mask``, for a structure
    ``structure_cols`` wide."""
    layer = detail_layer(output, mask)
    fine = None if layer is None else highpass(layer, output.shape[1] / structure_cols)
    return DetailPass(output, layer, fine)


# DNet and the fusion run on at most this many pixels; a larger photo's relief is computed
# there and resampled to the photo's size. 4 MP is a 2309x1732 relief: 0.065 mm per pixel on
# a 150 mm relief, finer than printers and most milling tools resolve, while a 12 MP photo
# at full resolution took 6.5 s more on 2 cores for detail nobody can make.
MAX_DETAIL_PIXELS = 4_000_000


def predict_relief(rgb: np.ndarray, mask: np.ndarray, *, networks: Networks, structure_size: int | None = None,
                   detail_weight: float = 1.0, max_detail_pixels: int = MAX_DETAIL_PIXELS,
                   canvas: np.ndarray | None = None, body_volume: float = 0.0,
                   instances: np.ndarray | None = None, full_size: bool = True, detail=...,
                   work: tuple[np.ndarray, np.ndarray] | None = None, mirror: bool = True) -> Prediction:
    """The relief of one photo of people.

    Args:
        rgb: ``(H, W, 3)`` float32 sRGB in [0, 1].
        mask: ``(H, W)`` bool, True on the persons.
        networks: from :func:`load_networks`.
        structure_size: SNet's long side, pixels (default: :func:`structure_side` of the
            mask); a photo no larger runs at its own size and without DNet.
        detail_weight: how much of DNet's detail to add (1 = as predicted).
        max_detail_pixels: DNet and the fusion work on the photo scaled down to at most
            this many pixels; the relief is then resampled to the photo's size.
        canvas: for an SNet conditioned on canvases, ``(4, h, w)`` float32
            (:data:`relief.networks.CANVAS_CHANNELS`), at the photo's size or a smaller one
            of its aspect, depths in the canvas's own pixels; None gives it empty canvases
            (flagged as nothing found), its fallback.
        body_volume: how much of the structure's broad shape comes from the body canvas
            (:func:`relief.core.volume.with_body_volume`; needs ``canvas``, any SNet); 0: none.
        instances: ``(H, W)`` instance ids of the persons (0 = background): with them, a
            person far smaller than the training persons gets a structure pass of its own
            (:mod:`relief.person_crops`), except with ``body_volume``; None: one pass.
        full_size: False leaves a photo larger than ``max_detail_pixels`` at the size DNet
            worked at (its mask in ``mask``), for :func:`relief.core.enlarge_relief` after
            the composition (a 12 MP photo's composition at a third of its pixels).
        detail: :func:`detail_pass` of these inputs, computed beforehand (beside other
            work: the canvases), or a :class:`concurrent.futures.Future` of it (DNet still
            running on another thread), waited for only after SNet and the structure's stand
            on the background, which run meanwhile (the wait counts in ``network``); ``...``
            (the default) runs DNet here.
        work: the photo's and mask's :func:`working_copy`, where the caller has made it
            (for :func:`detail_pass` too); None makes it here.
        mirror: SNet's structure is the mean of its output on the photo and on its mirror
            image (:func:`run_network`'s ``mirror``); DNet runs once.
    """
    full_rows, full_cols = mask.shape
    if rgb.shape != (full_rows, full_cols, 3):
        raise ValueError(f"photo is {rgb.shape} but the mask is {mask.shape}; they must have the same size")
    started = time.perf_counter()
    full_mask = mask
    rgb, mask = work if work is not None else working_copy(rgb, mask, max_detail_pixels)
    rows, cols = mask.shape
    scale = _structure_scale(mask, networks, structure_size)
    small = (max(1, round(cols * scale)), max(1, round(rows * scale)))
    rgb_small, mask_small = network_inputs(rgb, mask, small)
    canvas_small = canvas_at(canvas, small) if canvas is not None else None
    structure = run_network(networks.snet, rgb_small, mask_small, device=networks.device, canvas=canvas_small,
                            mirror=mirror)
    if detail is ...:
        detail = None
        if scale < 1.0 and networks.dnet is not None:
            detail = _detail_of(run_network(networks.dnet, rgb, mask, device=networks.device), mask, small[0])
    with_body = body_volume > 0 and canvas_small is not None and \
        bool(canvas_small[CANVAS_CHANNELS.index("body_covered")].any())
    labels, pieces = None, []
    if instances is not None and not with_body:
        instances = np.asarray(instances)
        at_work = instances if instances.shape == mask.shape else detector_map(instances, (cols, rows), nearest=True)
        labels = np.where(mask, at_work, 0)
        pieces = [(crop, _crop_structure(networks, rgb, mask, canvas, crop, mirror=mirror))
                  for crop in plan_crops(labels, scale, networks.snet_info)]
    network_seconds = time.perf_counter() - started

    started = time.perf_counter()
    # SNet's height stands on the background at zero: its gradients integrated with the
    # background held, at the structure resolution where it is cheap.
    if with_body:
        structure = _stand_with_body(structure, canvas_small, mask_small, body_volume, networks.snet_info)
    else:
        structure = stand_on_background(structure, mask_small)
    waited = 0.0
    if isinstance(detail, Future):
        # SNet and the stand above ran beside DNet's last layers (docs/benchmarks.md, SNet
        # beside DNet's thread).
        waiting = time.perf_counter()
        detail = detail.result()
        waited = time.perf_counter() - waiting
    layer = None if detail is None else detail.layer
    if detail is not None:
        # relief.core.fuse_scales, its detail layer kept for the persons' own passes.
        height = upsample_height(structure, detail.output.shape)
        if detail.fine is not None:
            height = height + detail_weight * detail.fine
    elif scale < 1.0:
        height = upsample_height(structure, (rows, cols))
    else:
        height = structure.astype(np.float64)
    if pieces:
        height = np.where(mask, np.maximum(height, 0.0), 0.0)
        for crop, piece in pieces:
            height = paste_person(height, _piece(crop, piece, layer, detail_weight), labels, crop.label, crop.box)
    if (rows, cols) != (full_rows, full_cols) and full_size:
        height, mask = upsample_height(height, (full_rows, full_cols)), full_mask
    relief = np.where(mask, np.maximum(height, 0.0), 0.0)
    crops = [{"person": crop.label, "box": list(crop.box), "size": list(crop.size), "zoom": round(crop.zoom, 3)}
             for crop, _ in pieces]
    return Prediction(relief, small, detail is not None,
                      {"network": network_seconds + waited, "fusion": time.perf_counter() - started - waited},
                      with_body, crops, mask)


def detail_pass(rgb: np.ndarray, mask: np.ndarray, *, networks: Networks, structure_size: int | None = None,
                max_detail_pixels: int = MAX_DETAIL_PIXELS) -> DetailPass | None:
    """DNet's share (:class:`DetailPass`) for :func:`predict_relief` of the same arguments
    (its ``detail``), or None where it runs no DNet: on its own, so that it can run beside the
    canvases, which DNet does not read (the canvases' pose and face models leave a core
    idle), and beside SNet. Given the :func:`working_copy` itself, it does not make it again."""
    rgb, mask = working_copy(rgb, mask, max_detail_pixels)
    scale = _structure_scale(mask, networks, structure_size)
    if networks.dnet is None or scale >= 1.0:
        return None
    output = run_network(networks.dnet, rgb, mask, device=networks.device)
    return _detail_of(output, mask, max(1, round(mask.shape[1] * scale)))


def working_copy(rgb: np.ndarray, mask: np.ndarray, max_detail_pixels: int = MAX_DETAIL_PIXELS
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The photo and mask DNet and the fusion work on: at most ``max_detail_pixels``
    (``(h, w, 3)`` float and ``(h, w)`` bool; the inputs themselves when they fit)."""
    rows, cols = mask.shape
    if rows * cols <= max_detail_pixels:
        return rgb, mask
    shrink = np.sqrt(max_detail_pixels / (rows * cols))
    work = (max(1, int(cols * shrink)), max(1, int(rows * shrink)))
    return np.clip(shrink_area(rgb, work), 0.0, 1.0), shrink_area(mask.astype(np.float32), work) > 0.5


def _structure_scale(mask: np.ndarray, networks: Networks, structure_size: int | None) -> float:
    """SNet's size against the working copy's (1: SNet at that size, and no DNet)."""
    side = structure_size or structure_side(mask, networks.snet_info)
    return min(1.0, side / max(mask.shape))


def _crop_structure(networks: Networks, rgb: np.ndarray, mask: np.ndarray, canvas: np.ndarray | None,
                    crop: PersonCrop, *, mirror: bool = False) -> np.ndarray:
    """SNet on one person's crop (:class:`relief.person_crops.PersonCrop`; ``rgb`` ``(H, W, 3)``
    and ``mask`` of the photo its box is in, ``canvas`` ``(4, h, w)`` of the photo's aspect or
    None): ``crop.size`` heights in the crop's pixels; ``mirror`` as :func:`run_network`'s."""
    x0, y0, x1, y1 = crop.box
    rgb_crop, mask_crop = network_inputs(rgb[y0:y1, x0:x1], mask[y0:y1, x0:x1], crop.size)
    canvas_crop = None
    if canvas is not None:
        factor = canvas.shape[2] / mask.shape[1]
        cx0, cy0 = int(x0 * factor), int(y0 * factor)
        cx1, cy1 = max(cx0 + 1, int(round(x1 * factor))), max(cy0 + 1, int(round(y1 * factor)))
        canvas_crop = canvas_at(canvas[:, cy0:cy1, cx0:cx1], crop.size)
    return run_network(networks.snet, rgb_crop, mask_crop, device=networks.device, canvas=canvas_crop, mirror=mirror)


def _piece(crop: PersonCrop, structure: np.ndarray, layer: np.ndarray | None, detail_weight: float) -> np.ndarray:
    """A person's own structure over its box, in the photo's pixel units, with DNet's detail
    (``layer``, :func:`relief.core.fusion.detail_layer`, or None) finer than the crop held."""
    x0, y0, x1, y1 = crop.box
    piece = upsample_height(structure, (y1 - y0, x1 - x0))
    if layer is not None and crop.zoom < 1.0:
        piece = piece + detail_weight * highpass(layer[y0:y1, x0:x1], 1.0 / crop.zoom)
    return piece


# The body canvas gives the shapes broader than this share of the persons' height (the
# Gaussian's standard deviation): the torso, the limbs. On the held-out v3 renders
# (relief-eval data/v3-heldout --limit 100 --body-volume W) the network's own broad shapes are the better ones: angular
# error 13.87 degrees without, 13.96 at --body-volume 0.3 and 14.86 at 1 with 0.1 here
# (0.03 cost more: 14.67 at 0.5, 16.78 at 1); on real photos, where the network is out of
# its domain, it rounds flat torsos. So it is an option, off by default.
BODY_VOLUME_SIGMA = 0.1


def _stand_with_body(structure: np.ndarray, canvas: np.ndarray, mask: np.ndarray, weight: float,
                     info: dict) -> np.ndarray:
    """:func:`relief.core.stand_on_background` of the structure with its broad shapes from the
    body canvas (``(4, h, w)`` at the structure's size)."""
    from relief.core.relief import stand_gradients_on_background
    from relief.core.volume import with_body_volume

    depth = canvas[CANVAS_CHANNELS.index("body_depth")]
    covered = canvas[CANVAS_CHANNELS.index("body_covered")] > 0.5
    sigma = max(1.0, BODY_VOLUME_SIGMA * (person_height_fraction(mask) or 1.0) * mask.shape[0])
    alpha = float(info.get("loss_params", {}).get("alpha", 4.0))
    face = canvas[CANVAS_CHANNELS.index("face_covered")] > 0.5
    gx, gy = with_body_volume(structure, depth, covered, mask, weight=weight, sigma_px=sigma, alpha=alpha, keep=face)
    return stand_gradients_on_background(gx, gy, mask)


def canvas_at(canvas: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(4, H, W)`` canvases resampled to ``size`` (``(width, height)``): coverage by area,
    depths by area and scaled with the pixels (a depth in pixels halves with the photo)."""
    channels, rows, cols = canvas.shape
    if channels != len(CANVAS_CHANNELS):
        raise ValueError(f"canvases have {len(CANVAS_CHANNELS)} channels ({', '.join(CANVAS_CHANNELS)}), "
                         f"got {channels}")
    if (cols, rows) == tuple(size):
        return canvas.astype(np.float32)
    factor = size[0] / cols
    out = [shrink_area(np.ascontiguousarray(channel, dtype=np.float32), size) for channel in canvas]
    for index, name in enumerate(CANVAS_CHANNELS):
        out[index] = out[index] * factor if name.endswith("depth") else (out[index] > 0.5).astype(np.float32)
    return np.stack(out).astype(np.float32)


def network_tensor(rgb: np.ndarray, mask: np.ndarray, *, dome: bool = False, canvas: np.ndarray | None = None):
    """What a network takes for ``(H, W, 3)`` RGB in [0, 1] and an ``(H, W)`` mask: the
    ``(1, 4, 5 or 9, H, W)`` float32 tensor of :func:`relief.networks.network_input` (with the
    mask's dome as a fifth channel when ``dome``, and ``canvas``, ``(4, H, W)``, after it).
    Training builds its items with the same function (``train.data.make_item``)."""
    import torch

    m = torch.from_numpy(np.ascontiguousarray(mask, dtype=np.float32))[None, None]
    x = torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32))[None]
    prior = torch.from_numpy(dome_height(mask > 0).astype(np.float32))[None, None] if dome else None
    extra = torch.from_numpy(np.ascontiguousarray(canvas, dtype=np.float32))[None] if canvas is not None else None
    return network_input(x, m, prior, extra)


def run_network(network, rgb: np.ndarray, mask: np.ndarray, *, device: str = "cpu",
                canvas: np.ndarray | None = None, mirror: bool = False) -> np.ndarray:
    """One network on ``(H, W, 3)`` RGB in [0, 1] and an ``(H, W)`` mask -> ``(H, W)`` float64;
    a canvas network gets ``canvas`` (``(4, H, W)``), or empty canvases without one.

    ``mirror``: the network also runs on the input mirrored left to right (in one batch of
    two), and the mean of its output and the mirror's output mirrored back is returned, the
    same for a photo and its mirror image. A person seen in a mirror has the same shape
    mirrored, so the two outputs estimate one relief, and their mean cancels part of what
    the network reads from one side only (the light's direction, the asymmetries of its
    layers): on the held-out v3 scenes SNet's error fell by 0.2 degrees (docs/training.md)."""
    import torch

    if needs_canvas(network):
        canvas = canvas if canvas is not None else np.zeros((len(CANVAS_CHANNELS),) + mask.shape, np.float32)
    else:
        canvas = None
    with torch.inference_mode():
        # Channels last: oneDNN's convolutions on the CPU run on it without reordering
        # every layer's input (DNet at 1024 px: see docs/benchmarks.md).
        x = network_tensor(rgb, mask, dome=needs_dome(network), canvas=canvas).to(device)
        if mirror:
            x = torch.cat([x, torch.flip(x, dims=(3,))])
        out = network(x.contiguous(memory_format=torch.channels_last))
        if mirror:
            out = 0.5 * (out[:1] + torch.flip(out[1:], dims=(3,)))
    return out[0, 0].double().cpu().numpy()

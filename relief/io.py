"""Reading height, depth and mask maps; writing height maps and previews. I/O lives here only.

Every reader raises :class:`InputError` with a one-line message that names the file and
says how to fix it, so a command can report it and go on with the next input.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import Image

from relief.atomic import atomic_path
from relief.exr import read_exr, write_exr

HEIGHT_MAP_SUFFIXES = (".exr", ".png", ".tif", ".tiff", ".npy")
# Channel names tried, in order, when an EXR file holds several channels.
_EXR_HEIGHT_CHANNELS = ("Z", "Y", "depth", "height", "R", "V")
# The EXR header attribute in which a depth or height map may state its pixel size, in the
# unit of its values (Photo2Relief's example files carry it).
PIXEL_SIZE_ATTRIBUTE = "pixel_size"


# A mask of fewer pixels than this cannot make a relief (the plate would be flat).
MIN_MASK_PIXELS = 9


class InputError(ValueError):
    """A bad input file; ``str(error)`` is one line naming the file and the fix."""


def read_height_map(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read a depth or height map.

    Supported: EXR (a single channel, or one named Z, Y, depth, height, R or V; Blender's
    multi-layer ``*.Depth.Z`` too), PNG and TIFF (greyscale 8/16-bit, 32-bit int or float;
    RGB only when its channels are equal), NPY (a 2-D numeric array; pickles refused).

    Returns:
        ``(values, info)``: ``(H, W)`` float64 values as stored, non-finite where the file
        has no value; ``info`` may hold ``"pixel_size"`` from an EXR header and
        ``"bit_depth"`` for integer images.
    Raises:
        InputError: unreadable or unsupported file, wrong shape, or no finite value.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in HEIGHT_MAP_SUFFIXES:
        raise InputError(
            f"{path}: unsupported file type {suffix or '(none)'}; use one of {', '.join(HEIGHT_MAP_SUFFIXES)}"
        )
    try:
        if suffix == ".exr":
            values, info = _read_exr_height(path)
        elif suffix == ".npy":
            values, info = np.load(path, allow_pickle=False), {}
        else:
            values, info = _read_image_height(path)
    except InputError:
        raise
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a {suffix[1:].upper()} file; name the file inside it") from None
    except FileNotFoundError:
        raise InputError(f"{path}: no such file (or a broken link); check the path") from None
    except Exception as error:
        detail = "the file is truncated or not an EXR file" if suffix == ".exr" else _one_line(error)
        raise InputError(
            f"{path}: cannot be read ({detail}); check that the file is a complete {suffix[1:].upper()} file"
        ) from None
    values = np.asarray(values)
    if np.iscomplexobj(values):
        raise InputError(f"{path}: holds complex numbers; save the real height values only")
    if values.ndim == 3 and values.shape[2] == 1:
        values = values[:, :, 0]
    if values.ndim != 2:
        raise InputError(
            f"{path}: expected a 2-D height map, got an array of shape {values.shape}; save one channel only"
        )
    if not (np.issubdtype(values.dtype, np.number) or values.dtype == bool):
        raise InputError(f"{path}: holds {values.dtype} values, not numbers; save a numeric array")
    if min(values.shape) < 2:
        raise InputError(f"{path}: is only {values.shape[0]}x{values.shape[1]} pixels; a height map needs at least 2x2")
    values = values.astype(np.float64)
    if not np.isfinite(values).any():
        raise InputError(f"{path}: has no finite value (all NaN or infinite); re-export the depth map")
    return values, info


def read_mask(path: str | os.PathLike, shape: tuple[int, int]) -> np.ndarray:
    """Read a subject mask: any non-zero (above half of the maximum for floats) pixel is subject.

    A PNG or TIFF with an alpha channel that is not opaque everywhere is read by its alpha
    (the mask drawn as a cut-out, whatever the colours under it).

    Args:
        path: PNG, TIFF, EXR or NPY file.
        shape: ``(H, W)`` the mask must have.
    Returns:
        ``(H, W)`` bool.
    Raises:
        InputError: unreadable, wrong size, or empty.
    """
    path = Path(path)
    values = _alpha_of(path)
    if values is None:
        values, _ = read_height_map(path)
    values = np.nan_to_num(values, nan=0.0)
    if values.shape != tuple(shape):
        raise InputError(
            f"{path}: mask is {values.shape[1]}x{values.shape[0]} but the map is {shape[1]}x{shape[0]} "
            "(width x height); resize the mask to match"
        )
    peak = values.max()
    mask = values > 0.5 * peak if peak > 0 else np.zeros(values.shape, dtype=bool)
    if not mask.any():
        raise InputError(f"{path}: mask is empty (no non-zero pixel); mark the subject with non-zero values")
    if mask.sum() < MIN_MASK_PIXELS:
        raise InputError(f"{path}: mask covers only {int(mask.sum())} pixel(s), too few for a relief; mark the whole "
                         f"subject (at least {MIN_MASK_PIXELS} pixels)")
    return mask


def _alpha_of(path: Path) -> np.ndarray | None:
    """The ``(H, W)`` alpha in [0, 1] of an image mask whose alpha is not opaque everywhere, else None."""
    if path.suffix.lower() not in (".png", ".tif", ".tiff"):
        return None
    try:
        with Image.open(path) as image:
            if image.mode not in ("RGBA", "LA", "PA") and not (image.mode == "P" and "transparency" in image.info):
                return None
            image.load()
            alpha = np.asarray(image.convert("RGBA"))[..., 3]
    except Exception:
        return None  # read_height_map reports what is wrong with the file
    return alpha.astype(np.float64) / 255.0 if alpha.min() < 255 else None


# zlib's fastest level for the PNGs a user gets: a 12 MP 16-bit height map in a third of the
# default level's (6) time, 10% larger; a preview in a third, 65% larger (a few MB at most).
PNG_COMPRESS_LEVEL = 1


def write_height_exr(path: str | os.PathLike, height: np.ndarray, *, attributes: dict | None = None) -> None:
    """Write a ``(H, W)`` height map as a float32 EXR (channel ``Y``), atomically."""
    write_exr(path, {"Y": np.asarray(height, dtype=np.float32)}, attributes=attributes)


def write_height_png16(path: str | os.PathLike, height: np.ndarray, *, top: float) -> None:
    """Write a ``(H, W)`` height map as a 16-bit greyscale PNG: 0 -> 0, ``top`` -> 65535.

    Values are clipped to ``[0, top]``. 16 bits give 65536 levels; 8-bit height maps show
    their 256 steps as terraces on a carved surface.
    """
    if not top > 0:
        raise ValueError(f"top must be positive, got {top}")
    levels = np.rint(np.clip(np.asarray(height, dtype=np.float64) / top, 0.0, 1.0) * 65535.0).astype(np.uint16)
    with atomic_path(path) as tmp:
        Image.fromarray(levels).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)


def write_grey_png(path: str | os.PathLike, brightness: np.ndarray) -> None:
    """Write a ``(H, W)`` brightness in [0, 1] as an 8-bit greyscale PNG, atomically."""
    grey = np.rint(np.clip(brightness, 0.0, 1.0) * 255.0).astype(np.uint8)
    with atomic_path(path) as tmp:
        Image.fromarray(grey).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)


def _read_exr_height(path: Path) -> tuple[np.ndarray, dict]:
    channels, header = read_exr(path)
    info = {}
    if PIXEL_SIZE_ATTRIBUTE in header:
        info["pixel_size"] = _pixel_size(path, header[PIXEL_SIZE_ATTRIBUTE])
    if len(channels) == 1:
        (values,) = channels.values()
        return _single_channel(path, values), info
    for wanted in _EXR_HEIGHT_CHANNELS:
        if wanted in channels:
            return channels[wanted], info
    blender_depth = [name for name in channels if name.endswith("Depth.Z")]
    if len(blender_depth) == 1:
        return channels[blender_depth[0]], info
    for group in ("RGB", "RGBA"):
        if group in channels:
            return _single_channel(path, channels[group][..., :3]), info
    raise InputError(f"{path}: no height channel among {sorted(channels)}; name the channel Z, Y or depth")


def _pixel_size(path: Path, value) -> float:
    """An EXR's ``pixel_size`` attribute as a positive finite number; InputError naming it otherwise."""
    try:
        size = float(value)
    except (TypeError, ValueError):
        size = None
    if size is None or isinstance(value, bool) or not np.isfinite(size) or size <= 0:
        raise InputError(f"{path}: its {PIXEL_SIZE_ATTRIBUTE} attribute is {value!r}, not a positive finite number; "
                         "fix the attribute or give --pixel-size")
    return size


def _read_image_height(path: Path) -> tuple[np.ndarray, dict]:
    with Image.open(path) as image:
        image.load()
        mode = image.mode
        if mode in ("RGB", "RGBA", "LA", "P"):
            rgb = np.asarray(image.convert("RGB"))
            return _single_channel(path, rgb), {"bit_depth": 8}
        values = np.asarray(image)
    bits = {"1": 1, "L": 8, "I;16": 16, "I;16B": 16, "I;16L": 16, "I": 32}.get(mode)
    return values, ({"bit_depth": bits} if bits else {})


def _single_channel(path: Path, values: np.ndarray) -> np.ndarray:
    """A colour array whose channels agree is greyscale; any other is refused."""
    if values.ndim == 3:
        if not all(np.array_equal(values[..., 0], values[..., k], equal_nan=True) for k in range(1, values.shape[2])):
            raise InputError(f"{path}: is a colour image, not a height map; save the height as one greyscale channel")
        values = values[..., 0]
    return values


def _one_line(error: Exception) -> str:
    return " ".join(str(error).split()) or type(error).__name__

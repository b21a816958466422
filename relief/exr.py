"""Single-part scanline EXR files through the OpenEXR module: numpy arrays in and out."""

from __future__ import annotations

import io
import os

import numpy as np
import OpenEXR

from relief.atomic import write_bytes_atomic
from relief.logs import third_party_quiet

_PIXEL_TYPES = (np.float16, np.float32, np.uint32)


def write_exr(path: str | os.PathLike, channels: dict[str, np.ndarray], *, attributes: dict | None = None) -> None:
    """Write channels to an EXR file atomically; see :func:`encode_exr`."""
    write_bytes_atomic(path, encode_exr(channels, attributes=attributes))


def encode_exr(channels: dict[str, np.ndarray], *, attributes: dict | None = None) -> bytes:
    """Encode channels as the bytes of a ZIP-compressed scanline EXR file.

    Args:
        channels: name -> array of shape ``(H, W)`` or ``(H, W, 3)`` / ``(H, W, 4)`` for a
            name such as ``"RGB"`` / ``"RGBA"``; dtype float16, float32 or uint32, stored
            as is (bit-exact).
        attributes: extra header attributes (str, int, or float, which EXR keeps as
            float32).
    """
    for name, array in channels.items():
        if array.dtype.type not in _PIXEL_TYPES:
            raise TypeError(f"EXR channel {name!r} has dtype {array.dtype}; use float16, float32 or uint32")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    header.update(attributes or {})
    contiguous = {name: np.ascontiguousarray(array) for name, array in channels.items()}
    buffer = io.BytesIO()
    with OpenEXR.File(header, contiguous) as exr:
        exr.write(buffer)
    return buffer.getvalue()


def read_exr(source) -> tuple[dict[str, np.ndarray], dict]:
    """Read an EXR file (a path or a binary file object), all of its parts.

    Returns:
        ``(channels, header)``: name -> array as stored (``RGB``/``RGBA`` groups come as one
        ``(H, W, 3|4)`` array), merged over the parts of a multi-part file such as
        Blender's multi-layer output; and the first part's header attributes.
    """
    # OpenEXR prints its own warning for a damaged file besides raising: keep it off stderr.
    with third_party_quiet(False), OpenEXR.File(source if hasattr(source, "read") else str(source)) as exr:
        channels = {}
        for part in exr.parts:
            channels.update({name: np.array(channel.pixels) for name, channel in part.channels.items()})
        if not exr.parts or not channels:
            raise ValueError("the file holds no image part")
        header = dict(exr.parts[0].header)
    return channels, header

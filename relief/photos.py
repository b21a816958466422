"""Reading photographs: JPEG, PNG, TIFF, WebP, BMP; 8/16 bit; grey, RGB, RGBA, CMYK; EXIF orientation.

Every failure is an :class:`relief.io.InputError` with one line naming the file and the fix.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps

from relief.io import InputError

PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".webp", ".bmp")
# Image files a user may have beside their photos that are not read, and what to do instead:
# named in one line each rather than passed over in silence (an iPhone's photos are HEIC).
NOT_READ = {
    **dict.fromkeys((".heic", ".heif", ".avif"), "save it as JPEG (most photo apps export it) and run again"),
    ".gif": "save it as PNG and run again (a GIF holds 256 colours, too few for a relief)",
    **dict.fromkeys((".dng", ".cr2", ".cr3", ".nef", ".arw", ".raf", ".orf", ".rw2"),
                    "develop the camera raw file to JPEG or TIFF and run again"),
}
MIN_SIDE = 32
# Decompression-bomb guard: larger photos are refused before they are decoded.
MAX_PIXELS = 80_000_000


@dataclass
class Photo:
    """A decoded photograph.

    Attributes:
        rgb: ``(H, W, 3)`` float32 sRGB in [0, 1], upright (EXIF orientation applied).
        alpha: ``(H, W)`` float32 in [0, 1], or None when the file has no (or an opaque) alpha.
    """

    rgb: np.ndarray
    alpha: np.ndarray | None


def not_read_message(path: Path) -> str:
    """The one line for an image file of a type in :data:`NOT_READ`."""
    kind = path.suffix.lower().lstrip(".").upper()
    return f"{path}: {kind} files are not read; {NOT_READ[path.suffix.lower()]}"


def read_photo(path: str | Path) -> Photo:
    """Decode a photograph; :class:`InputError` for anything that is not a usable photo."""
    path = Path(path)
    if path.suffix.lower() in NOT_READ:
        raise InputError(not_read_message(path))
    if path.suffix.lower() not in PHOTO_SUFFIXES:
        raise InputError(f"{path}: not a photo type ({path.suffix or 'no suffix'}); use JPEG, PNG, TIFF, WebP or BMP")
    # A pipe or a device named like a photo would block the read forever.
    if path.exists() and not path.is_file() and not path.is_dir():
        raise InputError(f"{path}: is not a regular file (a pipe, socket or device); give a photo file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                return _decoded(path, image)
    except InputError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise InputError(f"{path}: more pixels than the limit of {MAX_PIXELS // 1_000_000} megapixels "
                         "(decompression-bomb guard); downscale the photo") from None
    except Exception as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise InputError(f"{path}: cannot be read as an image ({detail}); check that the file is complete") from None


def read_small_photo(path: str | Path, max_pixels: int) -> Photo | None:
    """:func:`read_photo` of a JPEG or PNG file of at most ``max_pixels``, and safe on a thread
    beside another read: Pillow's JPEG or PNG reader opens it itself, which sets no warnings
    filter (``warnings.catch_warnings`` is not thread-safe) and needs none, as no photo this
    small sets off Pillow's decompression-bomb warning. None for any other file, or one it
    cannot read: :func:`read_photo` then reads it, or gives its error, in its turn."""
    from PIL import JpegImagePlugin, PngImagePlugin

    path = Path(path)
    reader = {".jpg": JpegImagePlugin.JpegImageFile, ".jpeg": JpegImagePlugin.JpegImageFile,
              ".png": PngImagePlugin.PngImageFile}.get(path.suffix.lower())
    if reader is None or not path.is_file():  # a pipe named like a photo would block the read forever
        return None
    try:
        with reader(path) as image:
            return _decoded(path, image) if image.width * image.height <= max_pixels else None
    except Exception:
        return None


def _decoded(path: Path, image: Image.Image) -> Photo:
    """An opened photo's :class:`Photo` (its size checked, decoded, turned upright)."""
    if image.width * image.height > MAX_PIXELS:
        raise InputError(f"{path}: {image.width}x{image.height} pixels is more than the limit of "
                         f"{MAX_PIXELS // 1_000_000} megapixels; downscale the photo")
    image.load()
    return _to_photo(path, ImageOps.exif_transpose(image))


def _to_photo(path: Path, image: Image.Image) -> Photo:
    if min(image.size) < MIN_SIDE:
        raise InputError(
            f"{path}: {image.width}x{image.height} pixels is too small; use a photo at least {MIN_SIDE} pixels "
            "on each side"
        )
    mode = image.mode
    alpha = None
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        grey = np.asarray(image, dtype=np.float32)
        grey = grey / (65535.0 if grey.max() > 255 or mode.startswith("I;16") else 255.0)
        rgb = np.repeat(grey[..., None], 3, axis=-1)
    elif mode == "F":
        grey = np.nan_to_num(np.asarray(image, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        rgb = np.repeat(np.clip(grey / max(float(grey.max()), 1e-6), 0, 1)[..., None], 3, axis=-1)
    else:
        # Scaled in place: a large photo's float copy is made once (80 MP: 0.96 GB, not twice that).
        if mode in ("RGBA", "LA", "PA") or (mode == "P" and "transparency" in image.info):
            rgba = np.asarray(image.convert("RGBA")).astype(np.float32)
            rgba /= 255.0
            alpha = rgba[..., 3]
            rgb = rgba[..., :3]
        else:  # RGB, grey, palette, CMYK: Pillow converts
            rgb = np.asarray(image.convert("RGB")).astype(np.float32)
            rgb /= 255.0
    if alpha is not None and alpha.min() >= 1.0:
        alpha = None
    return Photo(np.ascontiguousarray(rgb, dtype=np.float32), alpha)

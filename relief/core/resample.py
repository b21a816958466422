"""Resampling images: :func:`resize_image` (Pillow's float mode, per channel) and one function
per purpose built on it or on OpenCV (see below)."""

from __future__ import annotations

import numpy as np
from PIL import Image

_METHODS = {"box": Image.Resampling.BOX, "bilinear": Image.Resampling.BILINEAR,
            "bicubic": Image.Resampling.BICUBIC, "lanczos": Image.Resampling.LANCZOS}


def resize_image(image: np.ndarray, size: tuple[int, int], *, method: str = "bilinear") -> np.ndarray:
    """Resize ``(H, W)`` or ``(H, W, C)`` values to ``size`` = (width, height), as float32.

    Each channel is resampled in 32-bit float (no quantisation, no clipping: ringing filters
    such as ``lanczos`` may overshoot the input's range). A same-size call returns a float32
    copy unchanged.

    Args:
        image: values of any real dtype.
        size: (width, height) of the result, pixels, each at least 1.
        method: ``box``, ``bilinear``, ``bicubic`` or ``lanczos``.
    """
    if method not in _METHODS:
        raise ValueError(f"unknown resize method {method!r}; choose from {', '.join(_METHODS)}")
    width, height = (int(v) for v in size)
    if width < 1 or height < 1:
        raise ValueError(f"size must be at least 1x1, got {size}")
    image = np.asarray(image)
    if image.ndim not in (2, 3):
        raise ValueError(f"expected an (H, W) or (H, W, C) image, got shape {image.shape}")
    if image.shape[1::-1] == (width, height):
        return image.astype(np.float32)
    if method == "bilinear" and width >= image.shape[1] and height >= image.shape[0] and \
            (image.ndim == 2 or image.shape[2] <= 4):
        # Enlarging, OpenCV's bilinear is Pillow's to float32 rounding (both sample at the
        # pixel centres and neither smooths when enlarging) and runs on its threads: a
        # 1024 px mask to 12 MP in a twentieth of the time.
        import cv2

        resized = cv2.resize(np.ascontiguousarray(image, np.float32), (width, height), interpolation=cv2.INTER_LINEAR)
        return resized[..., None] if image.ndim == 3 and resized.ndim == 2 else resized
    if image.ndim == 3:
        return np.stack([resize_image(image[..., c], size, method=method) for c in range(image.shape[2])], axis=-1)
    resized = Image.fromarray(image.astype(np.float32), mode="F").resize((width, height), _METHODS[method])
    return np.asarray(resized, dtype=np.float32)


# One function per purpose. Prediction, training and the benchmarks prepare images only
# through these, so a photo reaches a network, a detector or a mesh the same way everywhere.

def photo_to_float(pixels: np.ndarray) -> np.ndarray:
    """8-bit ``(H, W, 3)`` pixels -> float32 sRGB in [0, 1] (a photo file's or a shard's).

    >>> photo_to_float(np.array([[[0, 51, 255]]], dtype=np.uint8))
    array([[[0. , 0.2, 1. ]]], dtype=float32)
    """
    pixels = np.asarray(pixels)
    if pixels.dtype != np.uint8:
        raise ValueError(f"expected 8-bit pixels, got {pixels.dtype}")
    return pixels.astype(np.float32) / 255.0


def network_inputs(rgb: np.ndarray, mask: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A photo and its mask at a network's resolution ``size`` = (width, height).

    The photo is resampled with Lanczos (sharp, as a camera of that resolution would see
    it) and clipped to [0, 1]; the mask bilinearly, then thresholded at a half. At the
    photo's own size both come back unchanged (the photo as float32), as in training,
    where crops are taken at the shards' resolution.

    Args:
        rgb: ``(H, W, 3)`` float sRGB in [0, 1].
        mask: ``(H, W)`` bool.

    Returns:
        ``(h, w, 3)`` float32 and ``(h, w)`` bool.

    >>> rgb, mask = network_inputs(np.ones((4, 6, 3)), np.ones((4, 6), bool), (3, 2))
    >>> rgb.shape, mask.shape, bool(mask.all())
    ((2, 3, 3), (2, 3), True)
    """
    rgb_small = np.clip(resize_image(rgb, size, method="lanczos"), 0.0, 1.0)
    mask_small = resize_image(np.asarray(mask).astype(np.float32), size, method="bilinear") > 0.5
    return rgb_small, mask_small


def shrink_area(values: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Values averaged over the area each output pixel covers -> float32, ``(H, W)`` or
    ``(H, W, C)`` to ``size`` = (width, height).

    For shrinking without aliasing where every input pixel should count equally: a very
    large photo's working copy, a height map coarsened for a mesh. Shrinking, OpenCV's
    ``INTER_AREA`` weighs each input pixel by the share of it an output pixel covers (ten
    pixels to four: 2.5 each), so every input pixel counts equally and the mean is kept;
    Pillow's box filter, used before, takes whole pixels by their centres (ten to four:
    three, two, three, two) and took 3-8x as long at 12 MP. Enlarging (any side) stays with
    Pillow's box (each output pixel the input pixel it falls in).

    >>> shrink_area(np.array([[0.0, 2.0, 4.0, 6.0]]), (2, 1))
    array([[1., 5.]], dtype=float32)
    >>> shrink_area(np.arange(10.0)[None], (4, 1))
    array([[0.8, 3.2, 5.8, 8.2]], dtype=float32)
    """
    values = np.asarray(values)
    width, height = (int(v) for v in size)
    if values.ndim in (2, 3) and 1 <= width <= values.shape[1] and 1 <= height <= values.shape[0] \
            and values.shape[1::-1] != (width, height):
        import cv2

        floats = np.ascontiguousarray(values, dtype=np.float32)
        channels = [floats] if floats.ndim == 2 else [floats[..., c:c + 4] for c in range(0, floats.shape[2], 4)]
        out = [cv2.resize(np.ascontiguousarray(c), (width, height), interpolation=cv2.INTER_AREA) for c in channels]
        out = [o[..., None] if o.ndim == 2 and c.ndim == 3 else o for o, c in zip(out, channels)]
        return out[0] if len(out) == 1 else np.concatenate(out, axis=2)
    return resize_image(values, size, method="box")


def detector_copy(rgb: np.ndarray, side: int) -> tuple[np.ndarray, float]:
    """A photo as the person detectors take it: 8-bit, its long side ``side`` pixels.

    OpenCV's area filter when shrinking and bilinear when enlarging, on the 8-bit pixels
    (the detectors were trained on 8-bit photos).

    Args:
        rgb: ``(H, W, 3)`` float in [0, 1].
        side: the long side of the copy, pixels.

    Returns:
        ``(h, w, 3)`` uint8, C-contiguous, and the scale factor ``side / max(H, W)``.
    """
    import cv2

    rows, cols = rgb.shape[:2]
    factor = side / max(rows, cols)
    size = (max(1, round(cols * factor)), max(1, round(rows * factor)))
    image = to_8bit(rgb)
    if size != (cols, rows):
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR)
    return np.ascontiguousarray(image), factor


def to_8bit(rgb: np.ndarray) -> np.ndarray:
    """Float values in [0, 1] (any shape) -> uint8, rounded half to even and clipped.

    float32 goes through OpenCV (negatives to zero, then scaled, rounded and saturated, on
    its threads: a 12 MP photo several times faster than numpy's four passes, the same
    bytes); other dtypes through numpy.

    >>> to_8bit(np.array([-0.1, 0.5 / 255, 1.5 / 255, 0.5, 1.2], np.float32)).tolist()
    [0, 0, 2, 128, 255]
    """
    import cv2

    rgb = np.asarray(rgb)
    if rgb.dtype == np.float32 and rgb.ndim in (2, 3) and (rgb.ndim == 2 or rgb.shape[2] <= 4):
        _, positive = cv2.threshold(rgb, 0, 0, cv2.THRESH_TOZERO)
        return cv2.convertScaleAbs(positive, alpha=255)
    # In place from here: a 12 MP photo is 144 MB a copy.
    scaled = np.multiply(rgb, 255, dtype=np.result_type(rgb.dtype, np.float32))
    np.rint(scaled, out=scaled)
    np.clip(scaled, 0, 255, out=scaled)
    return scaled.astype(np.uint8)


def detector_map(values: np.ndarray, size: tuple[int, int], *, nearest: bool = False) -> np.ndarray:
    """A detector's ``(h, w)`` output (a probability, or with ``nearest`` integer ids) at
    ``size`` = (width, height): bilinear for probabilities, nearest for ids (OpenCV)."""
    import cv2

    return cv2.resize(
        values, tuple(int(v) for v in size), interpolation=cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    )

"""What a phone does to a photo, applied to rendered training photos (numpy and Pillow).

Renders are clean; photos are not. Networks trained on renders alone carry over to real
photos when the renders meet the photos' defects in training (DAViD, ICCV 2025: strong
photometric augmentation). :func:`camera` draws, from one generator, a chain of what a
camera and its software do to an image, each with its own probability:

1. exposure and white balance (in linear light), then a tone curve (gamma and an S-curve),
   saturation and contrast: the colour jitter of v2, widened;
2. vignetting (the corners darker, by up to 40%);
3. lateral chromatic aberration (red and blue scaled about the centre by up to 0.4%);
4. sensor noise: shot noise that grows with the signal and read noise, in linear light;
5. sharpening halos (an unsharp mask, as phone pipelines apply);
6. JPEG compression at quality 40-95 (blocks, ringing, chroma subsampling).

Only the photo changes: the mask and the height target are those of the render. The same
generator state gives the same result (every draw comes from ``rng``), so a training
item is a function of (seed, epoch, worker, number) as before. Training applies it to
every network that consumes shards, in :func:`train.data.make_item`.
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

# How often each defect is drawn, and its range.
P_TONE, P_VIGNETTE, P_ABERRATION, P_NOISE, P_SHARPEN, P_JPEG = 0.8, 0.4, 0.3, 0.6, 0.4, 0.7
JPEG_QUALITY = (40, 95)
STYLES = ("colour", "camera")


def augment(image: np.ndarray, rng: np.random.Generator, *, style: str = "camera") -> np.ndarray:
    """``(H, W, 3)`` float32 sRGB in [0, 1] -> the same, augmented: ``colour`` (exposure, white
    balance, saturation, contrast) or ``camera`` (all of :func:`camera`)."""
    if style not in STYLES:
        raise ValueError(f"augmentation style must be one of {', '.join(STYLES)}, got {style!r}")
    return colour(image, rng) if style == "colour" else camera(image, rng)


def colour(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Exposure (in linear light), brightness, contrast, saturation and white balance jitter."""
    linear = image ** 2.2 * rng.uniform(0.6, 1.6) * rng.uniform(0.9, 1.1, 3)
    image = np.clip(linear, 0, 1) ** (1 / 2.2)
    grey = image.mean(axis=2, keepdims=True)
    image = grey + (image - grey) * rng.uniform(0.7, 1.3)  # saturation
    mean = image.mean()
    image = mean + (image - mean) * rng.uniform(0.8, 1.2)  # contrast
    return np.clip(image, 0.0, 1.0).astype(np.float32)


def camera(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The chain of the module doc; ``(H, W, 3)`` float32 in [0, 1] in and out.

    >>> out = camera(np.full((16, 16, 3), 0.5, np.float32), np.random.default_rng(0))
    >>> out.shape, out.dtype, bool(0 <= out.min() and out.max() <= 1)
    ((16, 16, 3), dtype('float32'), True)
    """
    image = colour(image, rng)
    # Every draw happens whether or not the defect is applied, so that one defect's
    # probability does not shift the others' random numbers.
    draws = rng.random(6)
    gamma, s_curve = rng.uniform(0.8, 1.25), rng.uniform(-0.15, 0.25)
    vignette = rng.uniform(0.1, 0.4)
    aberration = rng.uniform(-0.004, 0.004, 2)
    shot, read = rng.uniform(0.002, 0.03), rng.uniform(0.001, 0.01)
    noise_seed = int(rng.integers(2**31))
    amount, radius = rng.uniform(0.3, 1.5), rng.uniform(0.8, 2.0)
    quality = int(rng.integers(JPEG_QUALITY[0], JPEG_QUALITY[1] + 1))
    if draws[0] < P_TONE:
        image = tone_curve(image, gamma=gamma, s_curve=s_curve)
    if draws[1] < P_VIGNETTE:
        image = vignetting(image, strength=vignette)
    if draws[2] < P_ABERRATION:
        image = chromatic_aberration(image, red=aberration[0], blue=aberration[1])
    if draws[3] < P_NOISE:
        image = sensor_noise(image, shot=shot, read=read, rng=np.random.default_rng(noise_seed))
    if draws[4] < P_SHARPEN:
        image = sharpen(image, amount=amount, radius=radius)
    if draws[5] < P_JPEG:
        image = jpeg(image, quality=quality)
    return np.clip(image, 0.0, 1.0).astype(np.float32)


def tone_curve(image: np.ndarray, *, gamma: float, s_curve: float) -> np.ndarray:
    """A gamma, then an S-curve of strength ``s_curve`` (negative flattens); 0 and 1 stay.

    >>> tone_curve(np.array([0.0, 0.5, 1.0]), gamma=1.0, s_curve=0.2).round(3).tolist()
    [0.0, 0.5, 1.0]
    """
    x = np.clip(image, 0.0, 1.0) ** gamma
    return x + s_curve * x * (1 - x) * (2 * x - 1) * 2


def vignetting(image: np.ndarray, *, strength: float) -> np.ndarray:
    """Darken towards the corners: a cos^4-like falloff, ``strength`` the loss at the corners."""
    rows, cols = image.shape[:2]
    v, u = np.mgrid[0:rows, 0:cols].astype(np.float32)
    r2 = ((u - (cols - 1) / 2) / (cols / 2)) ** 2 + ((v - (rows - 1) / 2) / (rows / 2)) ** 2
    return image * (1 - strength * np.clip(r2 / 2, 0, 1) ** 1.5)[..., None]


def chromatic_aberration(image: np.ndarray, *, red: float, blue: float) -> np.ndarray:
    """Red and blue magnified about the centre by ``1 + red`` and ``1 + blue`` (lateral CA)."""
    out = image.copy()
    for channel, scale in ((0, red), (2, blue)):
        out[..., channel] = _magnify(image[..., channel], 1.0 + scale)
    return out


def sensor_noise(image: np.ndarray, *, shot: float, read: float, rng: np.random.Generator) -> np.ndarray:
    """Signal-dependent (shot, variance ``shot * signal``) and constant (read) noise in linear light."""
    linear = np.clip(image, 0, 1) ** 2.2
    sigma = np.sqrt(shot * linear + read**2)
    noisy = linear + sigma * rng.standard_normal(linear.shape).astype(np.float32)
    return np.clip(noisy, 0, 1) ** (1 / 2.2)


def sharpen(image: np.ndarray, *, amount: float, radius: float) -> np.ndarray:
    """Unsharp mask: ``image + amount * (image - blurred)``, which leaves halos at edges."""
    blurred = _blur(image, radius)
    return image + amount * (image - blurred)


def jpeg(image: np.ndarray, *, quality: int) -> np.ndarray:
    """Encode and decode as JPEG at ``quality`` (Pillow's default 4:2:0 chroma subsampling)."""
    pixels = np.clip(np.rint(image * 255), 0, 255).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="JPEG", quality=quality)
    return np.asarray(Image.open(buffer).convert("RGB"), dtype=np.float32) / 255.0


def _blur(image: np.ndarray, radius: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    return gaussian_filter(image, sigma=(radius, radius, 0))


def _magnify(channel: np.ndarray, scale: float) -> np.ndarray:
    from scipy.ndimage import map_coordinates

    rows, cols = channel.shape
    v, u = np.mgrid[0:rows, 0:cols].astype(np.float32)
    cv, cu = (rows - 1) / 2, (cols - 1) / 2
    return map_coordinates(channel, [cv + (v - cv) / scale, cu + (u - cu) / scale], order=1, mode="nearest")


"""Pictures printed on garments (recipe v3): text, numbers, logos, photos and bold graphics.

Pure Python (numpy and Pillow): :func:`print_image` draws a :class:`datagen.scene.Print` as
an RGBA picture, a function of the description alone, which the renderer projects onto the
front of the top as colour only. The geometry of the garment is untouched, so the networks
see albedo edges that are not height edges (the "unicef" on a football shirt must not come
out raised).

Fonts come from matplotlib's wheel (DejaVu, Bitstream Vera licence; STIX, SIL Open Font
Licence), which the project installs anyway.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFilter, ImageFont

from datagen.scene import Print

WIDTH_PX = 512
FONTS = ("DejaVuSans-Bold.ttf", "DejaVuSerif-Bold.ttf", "DejaVuSansMono-Bold.ttf", "STIXGeneralBol.ttf",
         "DejaVuSans.ttf", "DejaVuSerif.ttf")
KINDS = ("text", "number", "logo", "photo", "graphic")


def font_dir() -> Path:
    import matplotlib

    return Path(matplotlib.get_data_path()) / "fonts" / "ttf"


def print_image(spec: Print) -> np.ndarray:
    """The print as ``(H, 512, 4)`` uint8 RGBA (sRGB ink, alpha the coverage); ``H`` by its kind.

    >>> from datagen.scene import Print
    >>> image = print_image(Print("number", "23", ((0.9, 0.9, 0.1),), 0.2, 0.2, 7))
    >>> image.shape[1:], image.dtype.name, 0 < int((image[..., 3] > 0).sum()) < image[..., 3].size
    ((512, 4), 'uint8', True)
    """
    if spec.kind not in KINDS:
        raise ValueError(f"print kind must be one of {', '.join(KINDS)}, got {spec.kind!r}")
    rng = np.random.default_rng(spec.seed)
    inks = [tuple(int(round(255 * min(1.0, max(0.0, c)) ** (1 / 2.2))) for c in ink) for ink in spec.ink]
    draw = {"text": _text, "number": _number, "logo": _logo, "photo": _photo, "graphic": _graphic}[spec.kind]
    return np.asarray(draw(spec, rng, inks), dtype=np.uint8)


def _font(rng: np.random.Generator, size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.truetype(str(font_dir() / FONTS[int(rng.integers(len(FONTS)))]), size)


def _canvas(height: int) -> tuple[Image.Image, ImageDraw.ImageDraw]:
    image = Image.new("RGBA", (WIDTH_PX, height), (0, 0, 0, 0))
    return image, ImageDraw.Draw(image)


def _fit_text(draw, text: str, font_for, width: int) -> ImageFont.FreeTypeFont:
    """The largest font of ``font_for(size)`` whose line of ``text`` fits ``width`` pixels."""
    size = 220
    while size > 12:
        font = font_for(size)
        left, _, right, _ = draw.textbbox((0, 0), text, font=font)
        if right - left <= width:
            return font
        size = int(size * 0.85)
    return font_for(12)


def _text(spec: Print, rng, inks):
    """Words in one or two lines, sometimes with a band or a second colour."""
    lines = spec.text.split(" ", 1) if " " in spec.text and rng.random() < 0.5 else [spec.text]
    image, draw = _canvas(int(WIDTH_PX * (0.35 + 0.3 * len(lines))))
    seed = int(rng.integers(2**31))
    y = 10
    for index, line in enumerate(lines):
        font = _fit_text(draw, line, lambda size: _font(np.random.default_rng(seed), size), WIDTH_PX - 20)
        left, top, right, bottom = draw.textbbox((0, 0), line, font=font)
        draw.text(((WIDTH_PX - (right - left)) / 2 - left, y - top), line, font=font, fill=inks[index % len(inks)])
        y += bottom - top + 18
    if rng.random() < 0.4:  # an underline band
        draw.rectangle((30, min(y, image.height - 30), WIDTH_PX - 30, min(y + 20, image.height - 10)), fill=inks[-1])
    return image


def _number(spec: Print, rng, inks):
    """A sports number, often outlined in a second colour."""
    image, draw = _canvas(int(WIDTH_PX * 0.9))
    seed = int(rng.integers(2**31))
    font = _fit_text(draw, spec.text, lambda size: _font(np.random.default_rng(seed), int(size * 1.8)), WIDTH_PX - 60)
    left, top, right, bottom = draw.textbbox((0, 0), spec.text, font=font)
    origin = ((WIDTH_PX - (right - left)) / 2 - left, (image.height - (bottom - top)) / 2 - top)
    outline = inks[1] if len(inks) > 1 else None
    draw.text(origin, spec.text, font=font, fill=inks[0], stroke_width=8 if outline else 0, stroke_fill=outline)
    return image


def _logo(spec: Print, rng, inks):
    """Letters in or beside a filled shape (a disc, a shield, a band)."""
    image, draw = _canvas(WIDTH_PX)
    shape = int(rng.integers(3))
    box = (60, 60, WIDTH_PX - 60, WIDTH_PX - 60)
    if shape == 0:
        draw.ellipse(box, fill=inks[0])
    elif shape == 1:
        draw.polygon([(60, 60), (WIDTH_PX - 60, 60), (WIDTH_PX - 60, 300), (WIDTH_PX / 2, WIDTH_PX - 40), (60, 300)],
                     fill=inks[0])
    else:
        draw.rectangle((20, 170, WIDTH_PX - 20, WIDTH_PX - 170), fill=inks[0])
    letters = inks[1] if len(inks) > 1 else (255 - inks[0][0], 255 - inks[0][1], 255 - inks[0][2])
    seed = int(rng.integers(2**31))
    font = _fit_text(draw, spec.text, lambda size: _font(np.random.default_rng(seed), size), WIDTH_PX - 200)
    left, top, right, bottom = draw.textbbox((0, 0), spec.text, font=font)
    draw.text(((WIDTH_PX - (right - left)) / 2 - left, (WIDTH_PX - (bottom - top)) / 2 - top), spec.text, font=font,
              fill=letters)
    return image


def _photo(spec: Print, rng, inks):
    """A printed photograph: soft blobs and gradients of many colours in a frame."""
    height = int(WIDTH_PX * rng.uniform(0.7, 1.2))
    v, u = np.mgrid[0:height, 0:WIDTH_PX].astype(np.float32)
    picture = np.zeros((height, WIDTH_PX, 3), np.float32) + rng.uniform(0, 1, 3) * (v / height)[..., None]
    for _ in range(int(rng.integers(4, 10))):
        cu, cv, r = rng.uniform(0, WIDTH_PX), rng.uniform(0, height), rng.uniform(30, 180)
        weight = np.exp(-((u - cu) ** 2 + (v - cv) ** 2) / (2 * r * r))[..., None]
        picture = picture * (1 - weight) + rng.uniform(0, 1, 3) * weight
    rgba = np.dstack([np.clip(picture * 255, 0, 255), np.full((height, WIDTH_PX), 255.0)]).astype(np.uint8)
    image = Image.fromarray(rgba, "RGBA").filter(ImageFilter.GaussianBlur(2))
    if rng.random() < 0.5:
        ImageDraw.Draw(image).rectangle((0, 0, WIDTH_PX - 1, height - 1), outline=inks[0] + (255,), width=14)
    return image


def _graphic(spec: Print, rng, inks):
    """Bold shapes: bands, chevrons, circles and stars in the inks."""
    image, draw = _canvas(int(WIDTH_PX * rng.uniform(0.6, 1.1)))
    for index in range(int(rng.integers(2, 6))):
        ink = inks[index % len(inks)]
        kind = int(rng.integers(4))
        x, y = rng.uniform(0, WIDTH_PX), rng.uniform(0, image.height)
        r = rng.uniform(40, 160)
        if kind == 0:
            draw.rectangle((0, y - r / 4, WIDTH_PX, y + r / 4), fill=ink)
        elif kind == 1:
            draw.ellipse((x - r, y - r, x + r, y + r), fill=ink)
        elif kind == 2:
            draw.polygon([(x - r, y), (x, y - r), (x + r, y), (x, y - r / 2)], fill=ink)
        else:
            points = [(x + (r if k % 2 == 0 else r / 2.5) * np.sin(k * np.pi / 5),
                       y - (r if k % 2 == 0 else r / 2.5) * np.cos(k * np.pi / 5)) for k in range(10)]
            draw.polygon(points, fill=ink)
    return image

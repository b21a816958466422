"""Contact sheets: labelled rows of image tiles in one PNG (the one maker every command uses)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from relief.atomic import atomic_path

LABEL_HEIGHT = 14
BACKGROUND = (30, 30, 30)
TEXT = (235, 235, 235)


def as_rgb8(tile: np.ndarray) -> np.ndarray:
    """A tile as ``(H, W, 3)`` uint8: uint8 as is, floats taken as [0, 1]; grey repeated."""
    tile = np.asarray(tile)
    if tile.dtype != np.uint8:
        tile = np.rint(np.clip(np.nan_to_num(tile.astype(np.float64)), 0.0, 1.0) * 255).astype(np.uint8)
    if tile.ndim == 2:
        tile = np.repeat(tile[..., None], 3, axis=-1)
    return tile[..., :3]


def contact_sheet(rows: list[list[np.ndarray]], labels: list[str], out: str | Path, *,
                  cell: tuple[int, int] | None = None, columns: list[str] | None = None) -> Path:
    """Write rows of tiles, each row under its label, to the PNG ``out`` atomically.

    Args:
        rows: per row, tiles of shape ``(H, W)`` or ``(H, W, 3)`` (uint8, or floats in [0, 1]).
        labels: one line of text per row.
        cell: ``(width, height)``: every tile is shrunk to fit and centred in a cell of this
            size; None places tiles at their own size, side by side.
        columns: optional column titles, drawn over the first row's tiles.
    Returns:
        ``out`` as a Path.
    """
    if not rows or len(rows) != len(labels):
        raise ValueError(
            f"a contact sheet needs at least one row and one label per row, got {len(rows)} and {len(labels)}"
        )
    images = [[Image.fromarray(as_rgb8(tile)) for tile in row] for row in rows]
    if cell is not None:
        for row in images:
            for image in row:
                image.thumbnail(cell)
    widths = [sum(cell[0] if cell else image.width for image in row) for row in images]
    heights = [cell[1] if cell else max(image.height for image in row) for row in images]
    sheet = Image.new("RGB", (max(widths), sum(h + LABEL_HEIGHT for h in heights)), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    y = 0
    for row, label, height in zip(images, labels, heights):
        draw.text((3, y + 1), label, fill=TEXT)
        x = 0
        for image in row:
            width = cell[0] if cell else image.width
            offset = ((width - image.width) // 2, (height - image.height) // 2) if cell else (0, 0)
            sheet.paste(image, (x + offset[0], y + LABEL_HEIGHT + offset[1]))
            x += width
        y += height + LABEL_HEIGHT
    if columns:
        x = 0
        for title, image in zip(columns, images[0]):
            draw.text((x + 3, LABEL_HEIGHT + 2), title, fill=(255, 255, 0))
            x += cell[0] if cell else image.width
    out = Path(out)
    with atomic_path(out) as tmp:
        sheet.save(tmp, format="PNG")
    return out

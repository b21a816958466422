"""The names of the files a photo or a map gives.

Light (no torch): ``relief-from-depth`` uses it as well as :mod:`relief.pipeline`. A run
removes only what it wrote itself (:func:`relief.atomic.recording_writes`), never a file
because of its name.
"""

from __future__ import annotations

from pathlib import Path

from relief.masks import INSTANCES_SUFFIX, MASK_SUFFIX

# What a batch writes besides each photo's files.
SHEET_NAME = "contact-sheet.png"
# Endings of the files one photo gives (``<stem><ending>``); a folder of photos that holds
# our outputs skips them.
OUTPUT_ENDINGS = (MASK_SUFFIX, ".preview.png", ".relief.png", INSTANCES_SUFFIX, SHEET_NAME)
# The file of each export format.
FORMAT_ENDINGS = {"exr": ".relief.exr", "png": ".relief.png", "preview": ".preview.png"}


def export_files(out_dir: Path, stem: str, formats: tuple[str, ...]) -> list[Path]:
    """The files :func:`relief.export.export_relief` writes for ``stem``, and its ``.json``.

    >>> [p.name for p in export_files(Path("out"), "a", ("exr", "stl"))]
    ['a.json', 'a.relief.exr', 'a.stl']
    """
    return [out_dir / f"{stem}.json"] + [out_dir / f"{stem}{FORMAT_ENDINGS.get(f, '.' + f)}" for f in formats]

"""The names of the files a photo or a map gives, and removing what a failed one left.

Light (no torch): ``relief-from-depth`` uses it as well as :mod:`relief.pipeline`.
"""

from __future__ import annotations

import glob
from pathlib import Path

from relief.masks import INSTANCES_SUFFIX, MASK_SUFFIX

# What a batch writes besides each photo's files.
SHEET_NAME = "contact-sheet.png"
# Endings of the files one photo gives (``<stem><ending>``); a folder of photos that holds
# our outputs skips them.
OUTPUT_ENDINGS = (MASK_SUFFIX, ".preview.png", ".relief.png", INSTANCES_SUFFIX, SHEET_NAME)
REMOVABLE_ENDINGS = (".relief.", ".preview.", ".mask.", ".json", ".stl", ".obj", ".ply", ".3mf", ".instances.")


def remove_outputs(out_dir: Path, stem: str) -> None:
    """Delete what a failed input left, so that an output either is complete or is not there."""
    for path in out_dir.glob(f"{glob.escape(stem)}.*"):
        if path.is_file() and path.name[len(stem):].startswith(REMOVABLE_ENDINGS):
            path.unlink(missing_ok=True)

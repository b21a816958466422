"""Before and after: the reliefs two models make of the same photos, side by side.

    python -m train.compare_sheet PHOTOS... --before OLD_SNET --after NEW_SNET --out SHEET.png

Runs ``relief-predict`` (the real command, automatic masks or sidecars, default settings)
once per model into a temporary folder, then puts each photo beside the two shaded previews.
A model is given as its SNet file; its DNet is the ``dnet`` file beside it.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from relief.photos import read_photo
from relief.sheets import contact_sheet

CELL = (320, 320)


def previews(photos: list[Path], model: Path, out: Path) -> None:
    command = [str(Path(sys.executable).with_name("relief-predict")), *map(str, photos), "--out", str(out),
               "--model", str(model), "--formats", "preview", "--quiet"]
    subprocess.run(command, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="+", type=Path)
    parser.add_argument("--before", type=Path, required=True, help="the old model's SNet file")
    parser.add_argument("--after", type=Path, required=True, help="the new model's SNet file")
    parser.add_argument("--labels", default="before,after", help="the two models' column titles")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    before, after = args.labels.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        previews(args.photos, args.before, Path(tmp) / "before")
        previews(args.photos, args.after, Path(tmp) / "after")
        rows = []
        for photo in args.photos:
            shaded = [np.asarray(Image.open(Path(tmp) / side / f"{photo.stem}.preview.png").convert("RGB"))
                      for side in ("before", "after")]
            rows.append([read_photo(photo).rgb, *shaded])
    contact_sheet(rows, [photo.name for photo in args.photos], args.out, cell=CELL, columns=["photo", before, after])
    print(args.out)


if __name__ == "__main__":
    main()

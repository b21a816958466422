"""Benchmark of numbering instance ids (relief.labels.renumber) with few persons.

uint8 ids of at most ``FEW_IDS`` persons are numbered by one comparison per person and
OpenCV's column sums of it; the reference is the one-pass way (two weighted counts of every
pixel in 64-bit) that every other input still takes, run on the same ids as int64 in the same
process. Ids: three persons and a small fragment on a 1024x873 and on a 3000x4000 (12 MP)
frame, the sizes the mask step numbers; median of 7 alternating runs after a warm-up, the
ratio, and whether the two numberings are identical.

    python benchmarks/renumber.py
"""

from __future__ import annotations

import numpy as np
from alternating import alternating

from relief.labels import renumber


def main() -> None:
    for rows, cols in ((1024, 873), (4000, 3000)):
        ids = np.zeros((rows, cols), np.uint8)
        ids[rows // 8:rows - rows // 40, cols // 10:cols * 6 // 10] = 3
        ids[rows // 5:rows * 3 // 4, cols * 17 // 30:cols * 29 // 30] = 7
        ids[rows // 40:rows // 20, cols // 30:cols // 15] = 9
        wide = ids.astype(np.int64)
        medians, results = alternating({"one pass": lambda: renumber(wide, min_share=1e-4),
                                        "per person": lambda: renumber(ids, min_share=1e-4)}, repeats=7)
        a, b = medians["one pass"], medians["per person"]
        same = np.array_equal(results["one pass"], results["per person"])
        print(f"{cols}x{rows}, 3 persons: one pass {a * 1000:.1f} ms, per person {b * 1000:.1f} ms, "
              f"ratio {b / a:.2f}; identical: {same}", flush=True)


if __name__ == "__main__":
    main()

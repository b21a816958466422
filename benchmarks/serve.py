"""Benchmark of relief-serve: seconds from an upload to the relief drawn in the page's 3D view.

Starts ``relief-serve`` on 127.0.0.1 and drives its page in headless chromium (Debian's
chromium and chromium-driver): a warm-up photo first (the networks and the mask models load
on the first one), then examples/photos/grace_hopper.jpg resized to 1024 px on its long side,
three times; the median time from choosing the file to the mesh on the canvas, as the page
itself measures it (its performance marks; the driver polls slowly, so as not to take the
CPU the relief needs). Beside it, in
the same run, relief-predict's own time for that photo in the same process family
(``relief.pipeline.PhotoRunner.run`` with the server's formats) as the reference.

    python benchmarks/serve.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
# The browser harness is the web app's test's (tests/browser.py).
sys.path.insert(0, str(ROOT / "tests"))


def main() -> None:
    from relief.export import ExportOptions
    from relief.pipeline import PhotoRunner
    from relief.predict import PredictConfig
    from relief.serve.app import SERVED_FORMATS

    from browser import headless_chromium, open_page, page_seconds, start_server, upload_and_wait

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        image = Image.open(ROOT / "examples" / "photos" / "grace_hopper.jpg").convert("RGB")
        photos = []
        for index in range(4):
            path = tmp / f"photo{index}.png"
            image.resize((873, 1024), Image.Resampling.LANCZOS).save(path)
            photos.append(path)
        server, url = start_server()
        browser = headless_chromium()
        try:
            times = []
            for index, path in enumerate(photos):
                open_page(browser, url)
                if upload_and_wait(browser, path) != "done":
                    raise RuntimeError(f"{path}: the page reports a failure")
                if index:  # the first one is the warm-up
                    times.append(page_seconds(browser))
        finally:
            browser.quit()
            server.terminate()
        runner = PhotoRunner(PredictConfig(export=ExportOptions(formats=SERVED_FORMATS)))
        runner.run(photos[0], tmp / "cli")
        cli = []
        for _ in range(3):
            started = time.perf_counter()
            runner.run(photos[0], tmp / "cli")
            cli.append(time.perf_counter() - started)
    page, reference = sorted(times)[1], sorted(cli)[1]
    print(f"1024 px photo (873x1024), upload to 3D view in the page: {page:.2f} s (median of 3 after a warm-up); "
          f"relief-predict's work on it with the same formats ({', '.join(SERVED_FORMATS)}): {reference:.2f} s; "
          f"ratio {page / reference:.2f}")


if __name__ == "__main__":
    main()

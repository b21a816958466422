"""Benchmark of relief-serve's memory over many jobs: the server and its worker process
together, after 5 and after 30 jobs of the same photo (examples/photos/synthetic-seed114.png).

The server keeps no relief arrays (they live on disk in each job's folder) and runs the
jobs in one worker process; the figure to watch is the ratio of the two sizes (goal: at
most 1.10).

    python benchmarks/serve_memory.py [--jobs 30]
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the harness of the web app's test


def main() -> None:
    from browser import memory_bytes, start_server

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=30)
    args = parser.parse_args()
    photo = (ROOT / "examples" / "photos" / "synthetic-seed114.png").read_bytes()
    body = (b'--b0\r\nContent-Disposition: form-data; name="photo"; filename="p.png"\r\n\r\n' + photo
            + b"\r\n--b0--\r\n")
    process, url = start_server()
    try:
        sizes, started = {}, time.perf_counter()
        for number in range(1, args.jobs + 1):
            request = urllib.request.Request(f"{url}/api/jobs", data=body, method="POST",
                                             headers={"Content-Type": "multipart/form-data; boundary=b0"})
            job = json.loads(urllib.request.urlopen(request).read())
            while job["status"] not in ("done", "failed"):
                time.sleep(0.1)
                job = json.loads(urllib.request.urlopen(f"{url}/api/jobs/{job['id']}").read())
            if job["status"] != "done":
                raise RuntimeError(job["message"])
            if number in (5, args.jobs):
                sizes[number] = memory_bytes(process.pid)
        seconds = (time.perf_counter() - started) / args.jobs
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)
    ratio = sizes[args.jobs] / sizes[5]
    print(f"relief-serve, server and worker: {sizes[5] / 1e6:.0f} MB after 5 jobs, {sizes[args.jobs] / 1e6:.0f} MB "
          f"after {args.jobs} (ratio {ratio:.3f}, goal <= 1.10); {seconds:.2f} s per job")


if __name__ == "__main__":
    main()

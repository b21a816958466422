"""Delatin's adaptive triangulation of a height map, here or in a process beside this one.

pydelatin holds Python's lock for the whole triangulation (about 1 s for a 12 MP relief), so
a thread beside it cannot write the height maps and the preview meanwhile; a worker process
can. :class:`TriangulationWorker` is that process (``python -m relief.triangulate``): it gets
the heights in a temporary ``.npy`` file, memory-mapped (a 12 MP map pickled through a pipe
cost 0.12-0.18 s, the file 0.02 s), and writes the vertices and triangles to another, the
same as :func:`adaptive_triangulation` gives here; requests and answers are JSON lines on its
standard input and output. Not multiprocessing: its spawned children import the caller's
main script again, which a script without a ``__main__`` guard runs a second time.

Imports numpy only (pydelatin when a triangulation runs): the worker starts in about 0.2 s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np


def adaptive_triangulation(z_top: np.ndarray, max_triangles: int, max_error: float):
    """Delatin's triangulation of ``z_top`` (``(H, W)``) within ``max_error`` (its unit) and the
    budget of ``max_triangles`` for a closed solid (walls and base included).

    Returns ``(rows, cols, faces, error)``: the vertices' row and column indices (``(V,)``
    int64), the triangles (``(F, 3)`` int64, counter-clockwise seen from above: x along the
    columns, y up the image) and the largest vertical distance of a pixel centre from the
    surface. ValueError when the budget cannot hold the solid.
    """
    from pydelatin import Delatin

    rows, cols = z_top.shape
    # Walls and base cost about three triangles per boundary vertex; a first pass tells
    # how many the boundary gets, and the top's share is cut until the whole fits.
    budget = int(max_triangles)
    if budget < 16:
        raise ValueError(f"a triangle budget below 16 cannot close a solid, got {max_triangles}")
    top_budget = budget
    z = np.ascontiguousarray(z_top, dtype=np.float32)
    for _ in range(8):
        tin = Delatin(z, max_error=max_error, max_triangles=top_budget)
        verts = np.asarray(tin.vertices)
        cols_idx = np.rint(verts[:, 0]).astype(np.int64)
        # Delatin's y axis points up the image: y = 0 is the last row.
        rows_idx = (rows - 1) - np.rint(verts[:, 1]).astype(np.int64)
        faces = np.asarray(tin.triangles, dtype=np.int64)
        # Orient every triangle counter-clockwise seen from above (x right, y up the image).
        x, y = cols_idx.astype(np.float64), -rows_idx.astype(np.float64)
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        clockwise = (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a]) < 0
        faces[clockwise] = faces[clockwise][:, ::-1]
        on_edge = (cols_idx == 0) | (cols_idx == cols - 1) | (rows_idx == 0) | (rows_idx == rows - 1)
        total = len(faces) + 3 * int(on_edge.sum())
        if total <= budget:
            break
        top_budget = max(2, top_budget - (total - budget) - 1)
    else:
        raise ValueError(f"triangle budget {max_triangles} is too small for a {rows}x{cols} relief")
    return rows_idx, cols_idx, faces, float(tin.error)


class TriangulationWorker:
    """One process beside this one for :func:`adaptive_triangulation`, started on creation.

    :meth:`submit` starts a triangulation there and returns an object whose ``result()``
    is :func:`adaptive_triangulation`'s. Where the process cannot be started, or it died
    (killed for memory, say), the triangulation runs in this process instead, in
    ``result()``, with the same result: a lost worker never fails a photo. One
    triangulation at a time: a submit waits for the one before it.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._pending, self._count = None, 0
        self._folder = self._process = None
        try:  # no temporary folder or no process to be had: triangulations run here
            self._folder = tempfile.TemporaryDirectory(prefix="relief-triangulate-")
            self._process = subprocess.Popen(
                [sys.executable, "-m", "relief.triangulate"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL, cwd=str(Path(__file__).resolve().parents[1]))
        except OSError:
            pass

    @property
    def in_process(self) -> bool:
        """Whether triangulations run here (no worker, or it died)."""
        return self._process is None

    def submit(self, z_top: np.ndarray, max_triangles: int, max_error: float) -> _Triangulation:
        """Start ``adaptive_triangulation(z_top, max_triangles, max_error)``."""
        with self._lock:
            if self._pending is not None:
                self._pending.result()
            self._count += 1
            job = _Triangulation(self, (z_top, max_triangles, max_error))
            if self._process is not None:
                folder = Path(self._folder.name)
                heights, answer = folder / f"heights-{self._count}.npy", folder / f"mesh-{self._count}.npz"
                job.files = [heights, answer]  # its own, removed when it is collected
                try:
                    np.save(heights, np.ascontiguousarray(z_top, dtype=np.float32))
                except OSError:  # a full temporary disk: this one runs here
                    pass
                else:
                    request = {"heights": str(heights), "out": str(answer), "max_triangles": int(max_triangles),
                               "max_error": float(max_error)}
                    try:
                        self._process.stdin.write((json.dumps(request) + "\n").encode())
                        self._process.stdin.flush()
                        job.sent = True
                    except OSError:
                        self._lost()
            self._pending = job
            return job

    def _answer(self) -> dict | None:
        """The worker's answer to the request sent last; None if it died."""
        line = self._process.stdout.readline() if self._process is not None else b""
        if not line:
            self._lost()
            return None
        return json.loads(line)

    def _lost(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._end()

    def _end(self) -> None:
        """Close the pipes (the worker ends at the end of its input) and wait for the worker."""
        process, self._process = self._process, None
        for stream in (process.stdin, process.stdout):
            try:
                stream.close()
            except OSError:  # the input's last bytes could not be flushed to a dead worker
                pass
        process.wait()

    def close(self) -> None:
        with self._lock:
            if self._process is not None:
                self._end()
            if self._folder is not None:
                self._folder.cleanup()


class _Triangulation:
    """One :meth:`TriangulationWorker.submit`: ``result()`` waits for it (once)."""

    def __init__(self, worker: TriangulationWorker, arguments: tuple):
        self._worker, self._arguments = worker, arguments
        self.sent, self.files, self._done = False, [], None

    def result(self):
        if self._done is None:
            self._done = self._collect()
            if self._worker._pending is self:
                self._worker._pending = None
        if isinstance(self._done, Exception):
            raise self._done
        return self._done

    def _collect(self):
        answer = self._worker._answer() if self.sent else None
        try:
            if answer is not None and not answer["ok"]:
                return ValueError(answer["message"])
            if answer is not None:
                try:
                    with np.load(self.files[1], allow_pickle=False) as arrays:
                        return arrays["rows"], arrays["cols"], arrays["faces"], float(answer["error"])
                except (OSError, ValueError, KeyError):
                    pass  # its file unreadable: worked out here
            return adaptive_triangulation(*self._arguments)  # no worker: here
        except Exception as error:
            return error
        finally:
            for path in self.files:
                path.unlink(missing_ok=True)


def serve(requests=None, answers=None) -> None:
    """The worker's loop: a JSON request per line (``heights``: an ``.npy`` file, ``out``: the
    ``.npz`` to write, ``max_triangles``, ``max_error``), a JSON answer per line
    (``{"ok": true, "error": ...}`` or ``{"ok": false, "message": ...}``), until the input ends.
    ``requests`` and ``answers``: binary streams, standard input and output by default."""
    requests = requests if requests is not None else sys.stdin.buffer
    answers = answers if answers is not None else sys.stdout.buffer
    for line in requests:
        request = json.loads(line)
        try:
            rows, cols, faces, error = adaptive_triangulation(np.load(request["heights"], mmap_mode="r"),
                                                              request["max_triangles"], request["max_error"])
            out = Path(request["out"])
            partial = out.with_name(out.name + ".partial.npz")
            np.savez(partial, rows=rows, cols=cols, faces=faces)
            os.replace(partial, out)
            answer = {"ok": True, "error": error}
        except ValueError as problem:
            answer = {"ok": False, "message": str(problem)}
        answers.write((json.dumps(answer) + "\n").encode())
        answers.flush()


if __name__ == "__main__":
    serve()

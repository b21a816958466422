"""The triangulation worker gives the mesh this process gives, survives its own death, and
lets an export write the same files."""

import os
import signal

import numpy as np
import pytest
import trimesh

from relief.export import ExportOptions, export_relief
from relief.mesh import solid_size, solid_top
from relief.triangulate import TriangulationWorker, adaptive_triangulation


def _heads(rows=240, cols=180):
    """Two smooth figures on a flat background, mm."""
    yy, xx = np.mgrid[0:rows, 0:cols]
    relief = 4 * np.exp(-((xx - 60) ** 2 + (yy - 90) ** 2) / 900.0) + 3 * np.exp(-((xx - 130) ** 2 + (yy - 160) ** 2)
                                                                                 / 1500.0)
    return np.where(relief > 0.3, relief, 0.0)


@pytest.fixture
def worker():
    worker = TriangulationWorker()
    yield worker
    worker.close()


def _same(a, b):
    assert all(np.array_equal(x, y) for x, y in zip(a[:3], b[:3])) and a[3] == b[3]


def test_the_worker_triangulates_in_another_process_as_this_one_does(worker):
    top = solid_top(_heads(), solid_size((240, 180), long_side_mm=100, relief_depth_mm=5, base_mm=3))
    assert not worker.in_process and worker._process.pid != os.getpid()
    here = adaptive_triangulation(top, 20_000, 0.01)
    for _ in range(2):  # the worker serves one request after another
        _same(worker.submit(top, 20_000, 0.01).result(), here)
    # A submit before the last result was asked for waits for it; both are right.
    first = worker.submit(top, 20_000, 0.01)
    second = worker.submit(top, 1_500, 0.01)
    _same(first.result(), here)
    _same(second.result(), adaptive_triangulation(top, 1_500, 0.01))
    assert len(second.result()[2]) < len(here[2])
    assert not os.listdir(worker._folder.name)  # no heights or meshes left behind


def test_a_dead_worker_is_replaced_by_this_process_with_the_same_mesh(worker):
    top = solid_top(_heads(), solid_size((240, 180), long_side_mm=100, relief_depth_mm=5, base_mm=3))
    here = adaptive_triangulation(top, 20_000, 0.01)
    job = worker.submit(top, 20_000, 0.01)
    os.kill(worker._process.pid, signal.SIGKILL)  # killed mid-job, as the memory limit would
    _same(job.result(), here)
    assert worker.in_process
    _same(worker.submit(top, 20_000, 0.01).result(), here)


def test_the_workers_error_reaches_the_caller(worker):
    with pytest.raises(ValueError, match="below 16"):
        worker.submit(np.zeros((20, 20)), 10, 0.01).result()
    # Not lost for it: the next one runs there.
    worker.submit(np.zeros((20, 20)), 1000, 0.01).result()
    assert not worker.in_process


@pytest.mark.parametrize("polarity", ["emboss", "engrave"])
def test_an_export_with_the_worker_writes_the_same_mesh(worker, tmp_path, polarity):
    options = ExportOptions(formats=("exr", "preview", "stl", "3mf"), polarity=polarity)
    (tmp_path / "here").mkdir(), (tmp_path / "worker").mkdir()
    here = export_relief(_heads(), tmp_path / "here", "r", options)
    there = export_relief(_heads(), tmp_path / "worker", "r", options, triangulator=worker)
    for name in ("r.stl", "r.3mf", "r.preview.png", "r.relief.exr"):
        assert (tmp_path / "here" / name).read_bytes() == (tmp_path / "worker" / name).read_bytes()
    assert here.triangles == there.triangles and here.mesh_max_error_mm == there.mesh_max_error_mm <= 0.01
    assert trimesh.load(tmp_path / "worker" / "r.stl").is_watertight


def test_without_a_worker_process_the_triangulation_runs_here(monkeypatch, tmp_path):
    monkeypatch.setattr("sys.executable", str(tmp_path / "no-python"))  # nothing to start
    worker = TriangulationWorker()
    assert worker.in_process
    top = solid_top(_heads(), solid_size((240, 180), long_side_mm=100, relief_depth_mm=5, base_mm=3))
    _same(worker.submit(top, 20_000, 0.01).result(), adaptive_triangulation(top, 20_000, 0.01))
    worker.close()

"""relief-serve's queue: jobs run one at a time in a worker process, which a crash cannot take
the server down with.

The server's thread hands each job to a child process (the networks and detectors load
there, once per style) and waits for its answer. A photo that kills the child (a native
crash in a library, the memory limit) fails that job only: the child is started again for
the next one. Messages between the two are JSON. Each job's relief is kept on disk in its
folder (``.relief.npy``), so that a re-export needs no network and the server holds no
arrays; finished jobs expire (their folders removed) after :data:`JOB_LIFETIME_S` or when
more than :data:`MAX_JOBS` are kept.
"""

from __future__ import annotations

import json
import multiprocessing
import queue
import shutil
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from relief.export import ExportOptions

# The files a job gives the page; every file a job writes is one of these.
SERVED_FORMATS = ("exr", "png", "preview", "stl", "3mf", "obj", "glb")
RELIEF_FILE = ".relief.npy"  # hidden: never served
JOB_LIFETIME_S = 4 * 3600.0
MAX_JOBS = 200
# A worker process is replaced after this many jobs, so that whatever a library keeps
# between calls cannot pile up over a long session.
TASKS_PER_PROCESS = 100


@dataclass
class Job:
    """One uploaded photo and what became of it (its report has no server paths)."""

    id: str
    folder: Path
    photo: Path
    style: str
    persons: tuple[int, ...] | None
    options: ExportOptions
    composition: dict = field(default_factory=dict)  # PredictConfig's composition settings
    status: str = "queued"  # queued, running, done, failed
    message: str = ""
    report: dict = field(default_factory=dict)
    created: float = field(default_factory=time.monotonic)

    @property
    def has_relief(self) -> bool:
        return (self.folder / RELIEF_FILE).is_file()

    def files(self) -> dict[str, str]:
        """Kind -> file name of what the job wrote (for its download links)."""
        if not self.report:
            return {}
        files = {"photo": self.photo.name, "mask": Path(self.report["mask_file"]).name,
                 "instances": Path(self.report["instances_file"]).name, "json": f"{self.photo.stem}.json"}
        export = self.report.get("export") or {}
        files.update({kind: Path(path).name for kind, path in (export.get("files") or {}).items()})
        return files

    def zip_bytes(self) -> bytes:
        """The job's files (:meth:`files`) in one zip, in their own names."""
        import io
        import zipfile

        buffer = io.BytesIO()
        # Level 1: meshes and images are poorly compressible, and the user waits for it.
        with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as package:
            for name in sorted(set(self.files().values())):
                if (self.folder / name).is_file():
                    package.write(self.folder / name, name)
        return buffer.getvalue()

    def as_dict(self, position: int | None) -> dict:
        return {"id": self.id, "status": self.status, "message": self.message, "queue_position": position,
                "style": self.style, "persons": list(self.persons or ()), "options": asdict(self.options),
                "composition": self.composition, "report": self.report,
                "files": {**{kind: f"/api/jobs/{self.id}/files/{name}" for kind, name in self.files().items()},
                          **({"zip": f"/api/jobs/{self.id}/zip"} if self.status == "done" else {})}}


class Worker:
    """The queue of photos and re-exports, run by one thread over one worker process."""

    def __init__(self, root: Path, *, verbose: bool = False):
        self.root, self.verbose = root, verbose
        self.jobs: dict[str, Job] = {}
        self._queue: queue.Queue = queue.Queue()
        self._waiting: list[str] = []
        self._lock = threading.Lock()
        self._process = None
        self._connection = None
        self._tasks = 0
        threading.Thread(target=self._loop, daemon=True, name="relief-serve-worker").start()

    def submit(self, job: Job, task: str = "predict") -> None:
        self._expire()
        with self._lock:
            self.jobs[job.id] = job
            self._waiting.append(job.id)
        job.status = "queued"
        self._queue.put((task, job.id))

    def position(self, job_id: str) -> int | None:
        with self._lock:
            return self._waiting.index(job_id) + 1 if job_id in self._waiting else None

    def process_id(self) -> int | None:
        """The worker process's pid (None before the first job)."""
        process = self._process
        return process.pid if process is not None and process.is_alive() else None

    def stop(self) -> None:
        """End the worker process (the server is stopping)."""
        process = self._process
        if process is not None and process.is_alive():
            process.terminate()
            process.join(5)
            if process.is_alive():
                process.kill()

    def _expire(self) -> None:
        """Forget finished jobs past their lifetime, and the oldest beyond :data:`MAX_JOBS`."""
        now = time.monotonic()
        with self._lock:
            finished = sorted((j for j in self.jobs.values() if j.status in ("done", "failed")),
                              key=lambda j: j.created)
            old = [j for j in finished if now - j.created > JOB_LIFETIME_S]
            old += finished[len(old):max(len(old), len(self.jobs) - MAX_JOBS + 1)]
            for job in old:
                self.jobs.pop(job.id, None)
        for job in old:
            shutil.rmtree(job.folder, ignore_errors=True)

    def _loop(self) -> None:
        while True:
            task, job_id = self._queue.get()
            job = self.jobs.get(job_id)
            with self._lock:
                if job_id in self._waiting:
                    self._waiting.remove(job_id)
            if job is None:
                continue
            job.status = "running"
            try:
                answer = self._ask({"task": task, "folder": str(job.folder), "photo": str(job.photo),
                                    "style": job.style, "persons": list(job.persons or ()),
                                    "options": asdict(job.options), "composition": job.composition})
            except Exception as error:  # the queue must go on whatever happened to one job
                answer = {"ok": False, "message": f"{job.photo.name}: the job failed ({type(error).__name__}: "
                                                  f"{error}); try again"}
            if answer["ok"]:
                job.report, job.status, job.message = answer["report"], "done", ""
            else:
                job.status, job.message = "failed", answer["message"]

    def _ask(self, request: dict) -> dict:
        """Send one job to the worker process and wait for its answer; a crash is an answer too."""
        if self._process is None or not self._process.is_alive() or self._tasks >= TASKS_PER_PROCESS:
            self._start()
        self._tasks += 1
        try:
            self._connection.send_bytes(json.dumps(request).encode())
            while not self._connection.poll(0.2):
                if not self._process.is_alive():
                    return self._crashed(request)
            return json.loads(self._connection.recv_bytes())
        except (EOFError, OSError):  # the pipe broke: the process is gone or going
            self._process.join(5)
            return self._crashed(request)

    def _crashed(self, request: dict) -> dict:
        code = self._process.exitcode
        self._process = None
        how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        return {"ok": False, "message": f"{Path(request['photo']).name}: the relief worker stopped while working on "
                                        f"this photo ({how}); the server goes on: try a smaller or another copy of "
                                        "the photo"}

    def _start(self) -> None:
        self.stop()
        context = multiprocessing.get_context("spawn")  # a fresh interpreter: no threads or locks inherited
        parent, child = context.Pipe()
        self._process = context.Process(target=serve_jobs, args=(child, self.verbose), daemon=True,
                                        name="relief-serve-job")
        self._process.start()
        child.close()
        self._connection, self._tasks = parent, 0


def serve_jobs(connection, verbose: bool) -> None:
    """The worker process: answer job requests until the connection closes."""
    from relief.logs import quiet_process

    runners: dict = {}
    with quiet_process(verbose):
        while True:
            try:
                request = json.loads(connection.recv_bytes())
            except (EOFError, OSError):
                return
            connection.send_bytes(json.dumps(run_job(request, runners, verbose=verbose), default=str).encode())


def run_job(request: dict, runners: dict, *, verbose: bool = False) -> dict:
    """One ``predict`` or ``export`` request -> ``{"ok": True, "report": ...}`` or
    ``{"ok": False, "message": ...}`` (a one-line message in the page's words)."""
    import numpy as np

    from relief.atomic import write_bytes_atomic
    from relief.io import InputError
    from relief.masks import NoPersonFound
    from relief.model import ModelError
    from relief.pipeline import PhotoResult, PhotoRunner
    from relief.predict import PredictConfig
    from relief.settings import SettingError

    folder, photo = Path(request["folder"]), Path(request["photo"])
    try:
        style = request["style"]
        if style not in runners:
            config = PredictConfig(style=style, export=ExportOptions(formats=SERVED_FORMATS))
            runners[style] = PhotoRunner(config, verbose=verbose)
        runner = runners[style]
        options = ExportOptions(**{k: tuple(v) if k == "formats" else v for k, v in request["options"].items()})
        if request["task"] == "predict":
            runner.config = replace(runner.config, **request.get("composition", {}))
            result, relief = runner.relief(photo, folder, persons=tuple(request["persons"]) or None)
            np.save(folder / RELIEF_FILE, relief)
            (folder / ".result.json").write_text(json.dumps(asdict(result), default=str))
        else:
            relief = np.load(folder / RELIEF_FILE, allow_pickle=False)
            saved = json.loads((folder / ".result.json").read_text())
            saved.pop("export", None)
            result = PhotoResult(**{k: tuple(v) if k in ("size", "structure_size") else v for k, v in saved.items()})
        runner.export(result, relief, folder, photo.stem, options)
        report = _without_paths(runner.report(result), folder)
        write_bytes_atomic(folder / f"{photo.stem}.json", json.dumps(report, indent=2, default=str).encode())
        return {"ok": True, "report": report}
    except NoPersonFound:
        return {"ok": False, "message": f"{photo.name}: no person found; draw the persons in a mask and upload it "
                                        "with \"Use my own mask for this photo\""}
    except SettingError as error:
        return {"ok": False, "message": f"{photo.name}: {error.worded(error.setting.title)}"}
    except (InputError, ValueError, ModelError, RuntimeError) as error:
        text = str(error).replace(str(folder) + "/", "")
        return {"ok": False, "message": text if text.startswith(photo.name) else f"{photo.name}: {text}"}
    except OSError as error:
        return {"ok": False, "message": f"{photo.name}: cannot write the outputs ({error.strerror or error}); "
                                        "free disk space"}
    except Exception as error:
        text = str(error).replace(str(folder) + "/", "")
        return {"ok": False, "message": f"{photo.name}: failed unexpectedly ({type(error).__name__}: {text})"}


def _without_paths(value, folder: Path):
    """``value`` (a report) with the server's folder cut from every string: names only."""
    prefix = str(folder) + "/"
    if isinstance(value, dict):
        return {k: _without_paths(v, folder) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_without_paths(v, folder) for v in value]
    return value.replace(prefix, "") if isinstance(value, str) else value

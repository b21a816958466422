"""``relief-serve``: a local web app to make a relief from a photo, see it in 3D and download it.

A small ASGI app (Starlette, served by uvicorn): the web face of :mod:`relief.pipeline`,
beside ``relief-predict`` (:class:`relief.pipeline.PhotoRunner`; the networks load once
per server and style). Its settings are the described fields of :class:`ExportOptions`
and :class:`PredictConfig` (:mod:`relief.settings`): ``/api/defaults`` lists them and the
page builds its form from that list; requests are parsed with the same checks.
The page (``static/``) uses three.js 0.187.0 from the npm registry, vendored under
``static/vendor/three`` (MIT licence, checksums in ``SHA256SUMS``), so it works with the
network unplugged.

Photos are processed one at a time by one worker thread, in the order they came (a second
photo waits in the queue); changing a mesh setting re-exports the kept relief without
running the networks again. Uploads are limited in bytes here and in pixels by the same
guard as the CLI, and written only under the server's temporary folder, which is removed
when the server stops.
"""

from __future__ import annotations

import json
import queue
import re
import tempfile
import threading
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path

import click
import numpy as np

from relief.export import ExportOptions
from relief.io import InputError
from relief.logs import quiet_process
from relief.masks import MASK_SUFFIX
from relief.model import ModelError
from relief.photos import PHOTO_SUFFIXES
from relief.pipeline import PhotoResult, PhotoRunner
from relief.predict import PredictConfig
from relief.settings import SettingError, describe, from_text, parse, settings

STATIC = Path(__file__).parent / "static"
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
# The page's downloads; every file a job writes is one of these.
SERVED_FORMATS = ("exr", "png", "preview", "stl", "3mf")
# The settings a request may carry: the web-shown ones of both dataclasses, and persons.
PERSONS = next(s for s in settings(PredictConfig) if s.name == "persons")


@dataclass
class Job:
    """One uploaded photo and what became of it."""

    id: str
    folder: Path
    photo: Path
    style: str
    persons: tuple[int, ...] | None
    options: ExportOptions
    status: str = "queued"  # queued, running, done, failed
    message: str = ""
    report: dict = field(default_factory=dict)
    relief: np.ndarray | None = None
    result: PhotoResult | None = None

    def as_dict(self, position: int | None) -> dict:
        files = {}
        if self.result is not None:
            files["photo"] = self.photo.name
            files["mask"] = Path(self.result.mask_file).name
            files["instances"] = Path(self.result.instances_file).name
            if self.result.export is not None:
                files.update({kind: Path(path).name for kind, path in self.result.export.files.items()})
            files["json"] = f"{self.photo.stem}.json"
        return {
            "id": self.id,
            "status": self.status,
            "message": self.message,
            "queue_position": position,
            "style": self.style,
            "persons": list(self.persons or ()),
            "options": asdict(self.options),
            "report": self.report,
            "files": {kind: f"/api/jobs/{self.id}/files/{name}" for kind, name in files.items()},
        }


class Worker:
    """The queue of photos and re-exports, run by one thread; runners (networks) per style."""

    def __init__(self, root: Path, *, verbose: bool = False):
        self.root, self.verbose = root, verbose
        self.jobs: dict[str, Job] = {}
        self._queue: queue.Queue = queue.Queue()
        self._waiting: list[str] = []
        self._runners: dict[str, object] = {}
        self._lock = threading.Lock()
        threading.Thread(target=self._loop, daemon=True, name="relief-serve-worker").start()

    def submit(self, job: Job, task: str = "predict") -> None:
        with self._lock:
            self.jobs[job.id] = job
            self._waiting.append(job.id)
        job.status = "queued"
        self._queue.put((task, job.id))

    def position(self, job_id: str) -> int | None:
        with self._lock:
            return self._waiting.index(job_id) + 1 if job_id in self._waiting else None

    def runner(self, style: str) -> PhotoRunner:
        if style not in self._runners:
            config = PredictConfig(style=style, export=ExportOptions(formats=SERVED_FORMATS))
            self._runners[style] = PhotoRunner(config, verbose=self.verbose)
        return self._runners[style]

    def _loop(self) -> None:
        while True:
            task, job_id = self._queue.get()
            job = self.jobs[job_id]
            with self._lock:
                self._waiting.remove(job_id)
            job.status = "running"
            try:
                runner = self.runner(job.style)
                if task == "predict":
                    job.result, job.relief = runner.relief(job.photo, job.folder, persons=job.persons)
                runner.export(job.result, job.relief, job.folder, job.photo.stem, job.options)
                runner.write_report(job.result, job.folder)
                job.report = runner.report(job.result)
                job.status, job.message = "done", ""
            except SettingError as error:
                job.status, job.message = "failed", f"{job.photo.name}: {error.worded(error.setting.title)}"
            except (InputError, ValueError, ModelError, RuntimeError) as error:
                text = str(error)
                job.status, job.message = (
                    "failed",
                    text if text.startswith(str(job.photo)) else f"{job.photo.name}: {text}",
                )
                job.message = job.message.replace(str(job.folder) + "/", "")
            except OSError as error:
                job.status = "failed"
                job.message = f"{job.photo.name}: cannot write the outputs ({error.strerror or error}); free disk space"


def request_settings(values: dict, options: ExportOptions | None = None
                     ) -> tuple[str | None, tuple[int, ...] | None, ExportOptions]:
    """The style, persons and export options of a request's values (text, as a form sends
    them), over ``options`` (default: the server's); :class:`SettingError` for a bad one."""
    options = parse(ExportOptions, values, options or ExportOptions(formats=SERVED_FORMATS))
    config = parse(PredictConfig, values)
    persons = from_text(PERSONS, values.get("persons"))
    if persons is not None:
        PredictConfig(persons=persons)  # checked as the CLI checks it
    return config.style, persons, options


def safe_name(filename: str) -> str:
    """An upload's file name reduced to ``[A-Za-z0-9_-]`` and a photo suffix (no paths)."""
    name = Path(filename or "photo").name
    suffix = Path(name).suffix.lower()
    if suffix not in PHOTO_SUFFIXES:
        raise ValueError(f"{name}: not a photo type ({suffix or 'no suffix'}); use one of {', '.join(PHOTO_SUFFIXES)}")
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(name).stem)[:60] or "photo"
    return stem + suffix


class App:
    """The routes of the web app over one :class:`Worker` (see the module doc)."""

    def __init__(self, root: Path, *, verbose: bool = False):
        self.root = root
        self.worker = Worker(root, verbose=verbose)

    @staticmethod
    def error(message: str, status: int = 400):
        from starlette.responses import JSONResponse

        return JSONResponse({"error": message}, status_code=status)

    @staticmethod
    def answer(body: dict, status: int = 200):
        from starlette.responses import JSONResponse

        return JSONResponse(body, status_code=status)

    async def index(self, request):
        from starlette.responses import FileResponse

        return FileResponse(STATIC / "index.html")

    async def defaults(self, request):
        return self.answer({"settings": describe(PredictConfig) + describe(ExportOptions),
                            "max_upload_bytes": MAX_UPLOAD_BYTES})

    async def create_job(self, request):
        length = int(request.headers.get("content-length") or 0)
        if length > MAX_UPLOAD_BYTES:
            return self.error(f"the upload is {length / 1e6:.0f} MB, more than {MAX_UPLOAD_BYTES / 1e6:.0f} MB; "
                              "send a smaller photo", 413)
        form = await request.form(max_files=2, max_fields=20, max_part_size=MAX_UPLOAD_BYTES)
        upload = form.get("photo")
        if upload is None or not hasattr(upload, "read"):
            return self.error("no photo in the upload; choose a photo file")
        try:
            name = safe_name(upload.filename)
            style, persons, options = request_settings(dict(form))
        except SettingError as problem:
            return self.error(problem.worded(problem.setting.title))
        except ValueError as problem:
            return self.error(str(problem))
        job_id = uuid.uuid4().hex[:12]
        folder = self.root / job_id
        folder.mkdir()
        photo = folder / name
        photo.write_bytes(await upload.read())
        mask = form.get("mask")
        if mask is not None and hasattr(mask, "read"):
            data = await mask.read()
            if not data.startswith(b"\x89PNG"):
                return self.error(f"{Path(mask.filename or 'mask').name}: a mask must be a PNG (non-zero on the "
                                  "persons, the photo's size); save it as PNG")
            # Beside the photo under the sidecar name, where the pipeline's mask rule finds it.
            (folder / f"{photo.stem}{MASK_SUFFIX}").write_bytes(data)
        job = Job(job_id, folder, photo, style, persons, options)
        self.worker.submit(job)
        return self.answer(job.as_dict(self.worker.position(job_id)), 202)

    async def show_job(self, request):
        job = self.worker.jobs.get(request.path_params["job"])
        if job is None:
            return self.error("no such job", 404)
        return self.answer(job.as_dict(self.worker.position(job.id)))

    async def export_job(self, request):
        job = self.worker.jobs.get(request.path_params["job"])
        if job is None:
            return self.error("no such job", 404)
        if job.relief is None:
            return self.error("this photo has no relief to export; upload it again")
        try:
            values = await request.json()
            if not isinstance(values, dict):
                raise ValueError("the settings must be a JSON object")
            job.options = parse(ExportOptions, values, job.options)
        except SettingError as problem:
            return self.error(problem.worded(problem.setting.title))
        except (ValueError, json.JSONDecodeError) as problem:
            return self.error(str(problem))
        self.worker.submit(job, task="export")
        return self.answer(job.as_dict(self.worker.position(job.id)), 202)

    async def job_file(self, request):
        from starlette.responses import FileResponse

        job = self.worker.jobs.get(request.path_params["job"])
        name = request.path_params["name"]
        if job is None or "/" in name or name.startswith(".") or not (job.folder / name).is_file():
            return self.error("no such file", 404)
        return FileResponse(job.folder / name, filename=name)


def create_app(root: Path, *, verbose: bool = False):
    """The Starlette app, its files under ``root``."""
    from starlette.applications import Starlette
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    app = App(root, verbose=verbose)
    routes = [
        Route("/", app.index),
        Route("/api/defaults", app.defaults),
        Route("/api/jobs", app.create_job, methods=["POST"]),
        Route("/api/jobs/{job}", app.show_job),
        Route("/api/jobs/{job}/export", app.export_job, methods=["POST"]),
        Route("/api/jobs/{job}/files/{name}", app.job_file),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    return Starlette(routes=routes)


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.option("--host", default="127.0.0.1", help="Address to listen on; 0.0.0.0 lets other machines reach it.")
@click.option("--port", type=click.IntRange(min=1, max=65535), default=7860, help="Port to listen on.")
@click.option("--verbose", is_flag=True, help="Also show the log lines of the web server and third-party libraries.")
def main(host: str, port: int, verbose: bool):
    """Serve the relief web app: upload photos, see the mask and the relief in 3D, download meshes."""
    import uvicorn

    with tempfile.TemporaryDirectory(prefix="relief-serve-") as tmp:
        app = create_app(Path(tmp), verbose=verbose)
        reach = "only this machine can reach it" if host in ("127.0.0.1", "localhost") else \
            f"other machines can reach it on {host}"
        click.echo(f"relief-serve: http://{host}:{port}/ ({reach}; --host to change). Ctrl-C stops it.", err=True)
        # TensorFlow Lite and absl write to file descriptor 2 from their own threads.
        with quiet_process(verbose):
            uvicorn.run(app, host=host, port=port, log_level="info" if verbose else "warning")

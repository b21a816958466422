"""``relief-serve``: a local web app to make a relief from a photo, see it in 3D and download it.

A small ASGI app (Starlette, served by uvicorn): the web face of :mod:`relief.pipeline`,
beside ``relief-predict``. Its settings are the described fields of :class:`ExportOptions`
and :class:`PredictConfig` (:mod:`relief.settings`): ``/api/defaults`` lists them and the
page builds its form from that list; requests are parsed with the same checks. The page
(``static/``) uses three.js 0.187.0 from the npm registry, vendored under
``static/vendor/three`` (MIT licence, checksums in ``SHA256SUMS``), so it works with the
network unplugged.

Photos are processed one at a time in a worker process (:mod:`relief.serve.worker`), in
the order they came; a photo that crashes it fails alone. Changing a mesh setting
re-exports the kept relief without running the networks again. Only pages this server
serves may use it (:mod:`relief.serve.guard`: the Host, the origin, the body size while it
streams). Uploads are limited in bytes there and in pixels by the CLI's guard, and written
only under the server's temporary folder, which is removed when the server stops (Ctrl-C
or SIGTERM) and, if a server was killed, when the next one starts.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import signal
import tempfile
import time
import uuid
from pathlib import Path

import click

from relief.export import ExportOptions
from relief.logs import quiet_process
from relief.masks import MASK_SUFFIX
from relief.photos import NOT_READ, PHOTO_SUFFIXES, not_read_message
from relief.predict import COMPOSITION_SETTINGS, PredictConfig
from relief.serve.guard import Guard
from relief.serve.worker import SERVED_FORMATS, Job, Worker
from relief.settings import SettingError, describe, from_text, parse, settings

STATIC = Path(__file__).parent / "static"
MAX_UPLOAD_BYTES = 64 * 1024 * 1024
# The settings a request may carry: the web-shown ones of both dataclasses, and persons.
PERSONS = next(s for s in settings(PredictConfig) if s.name == "persons")
# Temporary folders are named for their server's process, so that a later server knows a dead one's.
TEMP_PREFIX = "relief-serve-"
# A form carries the photo, a mask, the persons and each setting once; a few spare.
MAX_FIELDS = len(describe(PredictConfig)) + len(describe(ExportOptions)) + 8
__all__ = ["SERVED_FORMATS", "create_app", "main"]


def request_settings(values: dict, options: ExportOptions | None = None
                     ) -> tuple[PredictConfig, tuple[int, ...] | None, ExportOptions]:
    """The prediction settings (style, composition), persons and export options of a
    request's values (text, as a form sends them), over ``options`` (default: the
    server's); :class:`SettingError` for a bad one."""
    options = parse(ExportOptions, values, options or ExportOptions(formats=SERVED_FORMATS))
    config = parse(PredictConfig, values)
    persons = from_text(PERSONS, values.get("persons"))
    if persons is not None:
        PredictConfig(persons=persons)  # checked as the CLI checks it
    return config, persons, options


def composition_of(config: PredictConfig) -> dict:
    return {name: getattr(config, name) for name in COMPOSITION_SETTINGS}


def safe_name(filename: str) -> str:
    """An upload's file name reduced to ``[A-Za-z0-9_-]`` and a photo suffix (no paths)."""
    name = Path(filename or "photo").name
    suffix = Path(name).suffix.lower()
    if suffix in NOT_READ:
        raise ValueError(not_read_message(Path(name)))
    if suffix not in PHOTO_SUFFIXES:
        raise ValueError(f"{name}: not a photo type ({suffix or 'no suffix'}); use one of {', '.join(PHOTO_SUFFIXES)}")
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(name).stem)[:60] or "photo"
    return stem + suffix


class App:
    """The routes of the web app over one :class:`Worker` (see the module doc)."""

    def __init__(self, root: Path, *, verbose: bool = False, max_upload_bytes: int = MAX_UPLOAD_BYTES):
        self.root, self.max_upload_bytes = root, max_upload_bytes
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
                            "max_upload_bytes": self.max_upload_bytes})

    async def create_job(self, request):
        try:
            length = int(request.headers.get("content-length") or 0)
        except ValueError:
            return self.error("the upload's Content-Length is not a number")
        if length > self.max_upload_bytes:
            return self.error(f"the upload is {length / 1e6:.0f} MB, more than {self.max_upload_bytes / 1e6:.0f} MB; "
                              "send a smaller photo", 413)
        # The guard counts the bytes as they stream in, whatever Content-Length said.
        form = await request.form(max_files=2, max_fields=MAX_FIELDS, max_part_size=self.max_upload_bytes)
        upload = form.get("photo")
        if upload is None or not hasattr(upload, "read"):
            return self.error("no photo in the upload; choose a photo file")
        try:
            name = safe_name(upload.filename)
            config, persons, options = request_settings(dict(form))
        except SettingError as problem:
            return self.error(problem.worded(problem.setting.title))
        except ValueError as problem:
            return self.error(str(problem))
        mask = form.get("mask")
        mask_data = await mask.read() if mask is not None and hasattr(mask, "read") else None
        if mask_data is not None and not mask_data.startswith(b"\x89PNG"):
            return self.error(f"{Path(mask.filename or 'mask').name}: a mask must be a PNG (non-zero on the "
                              "persons, the photo's size); save it as PNG")
        job_id = uuid.uuid4().hex[:12]
        folder = self.root / job_id
        folder.mkdir()
        photo = folder / name
        photo.write_bytes(await upload.read())
        if mask_data is not None:
            # Beside the photo under the sidecar name, where the pipeline's mask rule finds it.
            (folder / f"{photo.stem}{MASK_SUFFIX}").write_bytes(mask_data)
        job = Job(job_id, folder, photo, config.style, persons, options, composition=composition_of(config))
        self.worker.submit(job)
        return self.answer(job.as_dict(self.worker.position(job_id)), 202)

    async def show_job(self, request):
        """The job; with ``?wait=S`` (at most 10 s) the answer waits until the job has finished
        or S seconds have passed, so that a page learns of the end at once without polling fast."""
        job = self.worker.jobs.get(request.path_params["job"])
        if job is None:
            return self.error("no such job", 404)
        try:
            wait = min(max(float(request.query_params.get("wait", 0)), 0.0), 10.0)
        except ValueError:
            return self.error("wait must be a number of seconds")
        deadline = time.monotonic() + wait
        while job.status not in ("done", "failed") and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
        return self.answer(job.as_dict(self.worker.position(job.id)))

    async def export_job(self, request):
        job = self.worker.jobs.get(request.path_params["job"])
        if job is None:
            return self.error("no such job", 404)
        if not job.has_relief:
            return self.error("this photo has no relief to export; upload it again")
        if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
            return self.error("the settings must be sent as JSON (Content-Type: application/json)", 415)
        try:
            values = await request.json()
            if not isinstance(values, dict):
                raise ValueError("the settings must be a JSON object")
            options = parse(ExportOptions, values, job.options)
            config = parse(PredictConfig, values, PredictConfig(style=job.style, **job.composition))
        except SettingError as problem:
            return self.error(problem.worded(problem.setting.title))
        except (ValueError, json.JSONDecodeError) as problem:
            return self.error(str(problem))
        # The style picks the network and the composition shapes the relief before the export:
        # a change to either predicts again; any other setting only exports the kept relief again.
        composition = composition_of(config)
        task = "export" if composition == job.composition and config.style == job.style else "predict"
        job.options, job.composition, job.style = options, composition, config.style
        self.worker.submit(job, task=task)
        return self.answer(job.as_dict(self.worker.position(job.id)), 202)

    async def job_zip(self, request):
        """Every file the job wrote (photo, masks, report, height maps, meshes) in one zip."""
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import Response

        job = self.worker.jobs.get(request.path_params["job"])
        if job is None or job.status != "done":
            return self.error("no such finished job", 404)
        name = f"{job.photo.stem}-relief.zip"
        data = await run_in_threadpool(job.zip_bytes)
        return Response(data, media_type="application/zip",
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    async def job_file(self, request):
        from starlette.responses import FileResponse

        job = self.worker.jobs.get(request.path_params["job"])
        name = request.path_params["name"]
        if job is None or "/" in name or name.startswith(".") or not (job.folder / name).is_file():
            return self.error("no such file", 404)
        return FileResponse(job.folder / name, filename=name)


def create_app(root: Path, *, verbose: bool = False, host: str = "127.0.0.1",
               max_upload_bytes: int = MAX_UPLOAD_BYTES):
    """The ASGI app, its files under ``root``, guarded for a server bound to ``host``."""
    from starlette.applications import Starlette
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    app = App(root, verbose=verbose, max_upload_bytes=max_upload_bytes)
    routes = [
        Route("/", app.index),
        Route("/api/defaults", app.defaults),
        Route("/api/jobs", app.create_job, methods=["POST"]),
        Route("/api/jobs/{job}", app.show_job),
        Route("/api/jobs/{job}/export", app.export_job, methods=["POST"]),
        Route("/api/jobs/{job}/files/{name}", app.job_file),
        Route("/api/jobs/{job}/zip", app.job_zip),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    @contextlib.asynccontextmanager
    async def lifespan(_):
        yield
        app.worker.stop()  # the worker process ends with the server

    starlette = Starlette(routes=routes, lifespan=lifespan)
    return Guard(starlette, host=host, max_upload_bytes=max_upload_bytes)


def remove_stale_folders(parent: Path | None = None) -> list[Path]:
    """Remove the temporary folders of relief-serve processes that no longer run (killed, or
    crashed before they could clean up); returns them."""
    from relief.atomic import partial_writer_alive

    removed = []
    for folder in Path(parent or tempfile.gettempdir()).glob(f"{TEMP_PREFIX}*"):
        pid = folder.name[len(TEMP_PREFIX):].split("-", 1)[0]
        if folder.is_dir() and pid.isdigit() and not partial_writer_alive(f".x.partial-{pid}"):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


@click.command(context_settings={"help_option_names": ["-h", "--help"], "show_default": True})
@click.option("--host", default="127.0.0.1", help="Address to listen on; 0.0.0.0 lets other machines reach it.")
@click.option("--port", type=click.IntRange(min=1, max=65535), default=7860, help="Port to listen on.")
@click.option("--max-upload-mb", type=click.FloatRange(min=0.1, max=4096), default=MAX_UPLOAD_BYTES / 1e6,
              help="Largest upload accepted, MB.")
@click.option("--verbose", is_flag=True, help="Also show the log lines of the web server and third-party libraries.")
def main(host: str, port: int, max_upload_mb: float, verbose: bool):
    """Serve the relief web app: upload photos, see the mask and the relief in 3D, download meshes."""
    import uvicorn

    remove_stale_folders()
    tmp = Path(tempfile.mkdtemp(prefix=f"{TEMP_PREFIX}{os.getpid()}-"))
    # uvicorn stops on SIGINT and SIGTERM by itself; this covers a SIGTERM before it runs.
    signal.signal(signal.SIGTERM, lambda signum, frame: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        app = create_app(tmp, verbose=verbose, host=host, max_upload_bytes=int(max_upload_mb * 1e6))
        reach = "only this machine can reach it" if host in ("127.0.0.1", "localhost", "::1") else \
            f"other machines can reach it on {host}"
        click.echo(f"relief-serve: http://{host}:{port}/ ({reach}; --host to change). Ctrl-C stops it.", err=True)
        # TensorFlow Lite and absl write to file descriptor 2 from their own threads.
        with quiet_process(verbose):
            uvicorn.run(app, host=host, port=port, log_level="info" if verbose else "warning")
    except KeyboardInterrupt:
        pass
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

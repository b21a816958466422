"""The photo job as a library: photos in, reliefs and their files out.

:class:`PhotoRunner` does one photo: read it, take or find its person mask, keep the
persons asked for, :func:`relief.predict.predict_relief`, and write the files
(:func:`relief.export.export_relief`) with a JSON report. ``relief-predict`` and
``relief-serve`` are two faces over it: the first runs it over a batch from the command
line, the second from a web page's queue. Neither imports the other.

Also here: which files a photo gives (their names), collecting the photos of a batch, and
removing what a failed photo left.
"""

from __future__ import annotations

import contextvars
import json
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from relief import __version__
from relief.atomic import sha256_of, write_bytes_atomic
from relief.core import enlarge_relief, shrink_area
from relief.core.compose import (
    add_face_depth,
    emphasise_faces,
    face_features,
    frame_cut,
    frame_factor,
    robust_level,
    sink_frame_edges,
)
from relief.detectors import close_with
from relief.export import ExportOptions, ExportReport, draft_warnings, export_relief
from relief.io import InputError, write_grey_png
from relief.labels import ids_present
from relief.logs import third_party_quiet
from relief.masks import (
    INSTANCES_SUFFIX,
    MASK_SUFFIX,
    choose_mask,
    mask_warnings,
    sidecar_mask_path,
    write_instances_png,
)
from relief.networks import needs_canvas
from relief.outputs import OUTPUT_ENDINGS, SHEET_NAME, export_files  # noqa: F401 - the faces' names for them
from relief.persons import PersonSegmenter
from relief.photos import NOT_READ, PHOTO_SUFFIXES, not_read_message, read_photo, read_small_photo
from relief.predict import MAX_STRUCTURE_SIDE, PredictConfig, detail_pass, load_networks, predict_relief, working_copy


def collect_photos(inputs: list[Path]) -> tuple[list[Path], list[str]]:
    """The photos named, and every photo in named folders (sorted), masks and our outputs excluded.

    Returns the photos and one line per input that is refused before any work: a missing
    path, a second photo with the stem of an earlier one (its outputs would overwrite them).
    """
    photos, problems, stems = [], [], {}
    for item in inputs:
        if item.is_dir():
            found = sorted(p for p in item.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES and p.is_file()
                           and not p.name.endswith(OUTPUT_ENDINGS) and not p.name.startswith("."))
            unread = sorted(p for p in item.iterdir() if p.suffix.lower() in NOT_READ and not p.name.startswith("."))
            problems += [not_read_message(p) for p in unread]
            if not found:
                if not unread:
                    problems.append(f"{item}: is a folder without photos ({', '.join(PHOTO_SUFFIXES)}); check the path")
                continue
        elif item.is_symlink() and not item.exists():
            problems.append(f"{item}: is a broken link (its target is missing); fix or remove the link")
            continue
        elif not item.exists():
            problems.append(f"{item}: no such file or folder; check the path")
            continue
        else:
            found = [item]
        for photo in found:
            earlier = stems.get(photo.stem)
            if earlier is not None and earlier.resolve() != photo.resolve():
                problems.append(f"{photo}: has the same name as {earlier}, whose outputs it would overwrite; "
                                "rename one of them")
                continue
            if earlier is None:
                stems[photo.stem] = photo
                photos.append(photo)
    return photos, problems


def find_sidecar(photo: Path, mask_dir: str | Path | None, out_dir: Path) -> Path | None:
    """The user's mask for ``photo`` (:func:`relief.masks.sidecar_mask_path`), or None.

    A mask a run wrote itself is not a sidecar: with ``--out`` the photos' folder, the
    ``<stem>.mask.png`` of an earlier run would otherwise be read back as the user's (the
    run's ``<stem>.json`` records the mask it wrote by its SHA-256; an edited mask differs).
    """
    candidate = sidecar_mask_path(photo, Path(mask_dir) if mask_dir else None)
    if candidate is None:
        return None
    report = out_dir / f"{photo.stem}.json"
    try:
        written = json.loads(report.read_text()).get("mask_sha256") if report.is_file() else None
    except (OSError, ValueError, AttributeError):
        written = None
    if written and _same_file(candidate, out_dir / f"{photo.stem}{MASK_SUFFIX}") and sha256_of(candidate) == written:
        return None
    return candidate


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


def check_outputs(photos: list[Path], out_dir: Path, config: PredictConfig, run_files: tuple[str, ...] = ()
                  ) -> tuple[list[Path], list[str]]:
    """The photos whose outputs collide with no input and no file of the run itself, and one
    line for each photo refused (before any work).

    A photo's outputs are ``<out>/<stem>`` with its masks, its formats and ``.json``;
    ``run_files`` are names the run writes in ``out_dir`` (its contact sheet and report). An
    output may not be another photo or a sidecar mask (its own sidecar excepted: the mask a
    photo uses is never overwritten), and no photo may have the name of a run file.
    """
    mask_dir = Path(config.mask_dir) if config.mask_dir else None
    sidecars = {photo: sidecar_mask_path(photo, mask_dir) for photo in photos}
    inputs = {path.resolve(): path for path in [*photos, *(s for s in sidecars.values() if s is not None)]}
    run = {(out_dir / name).resolve(): name for name in run_files}
    kept, problems = [], []
    for photo in photos:
        own = sidecars[photo].resolve() if sidecars[photo] is not None else None
        clash = f"has the name of the run's {run[photo.resolve()]}, which would overwrite it" \
            if photo.resolve() in run else None
        for path in output_files(out_dir, photo.stem, config):
            target = path.resolve()
            if clash is None and target in run:
                clash = f"its output {path.name} would overwrite the run's {run[target]}"
            elif clash is None and target in inputs and target != own:
                clash = f"its output {path.name} would overwrite the input {inputs[target]}"
        if clash:
            problems.append(f"{photo}: {clash}; rename the photo or choose another --out")
        else:
            kept.append(photo)
    return kept, problems


def output_files(out_dir: Path, stem: str, config: PredictConfig) -> list[Path]:
    """Every file a photo ``stem`` may give in ``out_dir`` with ``config``."""
    masks = [out_dir / f"{stem}{MASK_SUFFIX}", out_dir / f"{stem}{INSTANCES_SUFFIX}"]
    return masks + export_files(out_dir, stem, () if config.mask_only else config.export.formats)


def keep_persons(instances: np.ndarray, wanted: tuple[int, ...], photo_path: Path) -> np.ndarray:
    """Only the persons ``wanted`` (their ids); InputError naming the photo if one is not there."""
    found = int(instances.max())
    missing = [k for k in wanted if not (instances == k).any()]
    if missing:
        raise InputError(
            f"{photo_path}: no person {', '.join(map(str, missing))} (found {found}: ids 1-{found}, left to "
            f"right, see its {INSTANCES_SUFFIX}); choose from those with --persons"
        )
    return np.where(np.isin(instances, wanted), instances, 0).astype(np.uint8)


@dataclass
class PhotoResult:
    """What became of one photo (its JSON report)."""

    photo: str
    mask_source: str = ""
    size: tuple[int, int] = (0, 0)
    structure_size: tuple[int, int] = (0, 0)
    used_detail: bool = False
    person_crops: list = field(default_factory=list)  # relief.predict.Prediction.person_crops
    seconds: dict = field(default_factory=dict)
    export: ExportReport | None = None
    mask_file: str = ""
    instances_file: str = ""
    persons_found: int = 0
    persons_kept: list[int] = field(default_factory=list)
    mask_sha256: str = ""
    warnings: list[str] = field(default_factory=list)
    composition: dict = field(default_factory=dict)


@dataclass
class CompositionParts:
    """What :func:`compose` needs that reads no height, from :func:`composition_parts`:
    ``frame`` is :func:`relief.core.compose.frame_factor` (None: nobody is cut by the frame,
    or the config keeps the edges), ``face`` :func:`relief.core.compose.face_features` (None:
    none to add), ``face_px`` the faces' typical side (pixels) and ``cut_by_frame`` whether
    the frame cuts a person."""

    frame: np.ndarray | None
    face: np.ndarray | None
    face_px: float
    cut_by_frame: bool


def composition_parts(mask: np.ndarray, config: PredictConfig, faces=(), canvas=None) -> CompositionParts:
    """The :class:`CompositionParts` of :func:`compose` of the same arguments: they depend on
    the mask and the face canvas only, so the photo job works them out on a thread beside
    SNet (docs/benchmarks.md, the composition's parts beside SNet)."""
    cut = bool(frame_cut(mask).any())
    frame = frame_factor(mask, fade_px=config.frame_fade * max(mask.shape)) \
        if config.frame_edges == "sink" and cut else None
    side, face = 0.0, None
    if config.face_depth > 0 and canvas is not None and sum(canvas.found) and len(faces):
        side = float(np.median([max(x1 - x0, y1 - y0) for x0, y0, x1, y1 in faces]))
        face = face_features(mask, canvas.depth, canvas.covered, face_px=side)
    return CompositionParts(frame, face, side, cut)


def compose(height: np.ndarray, mask: np.ndarray, config: PredictConfig, faces=(), canvas=None, persons=None,
            parts: CompositionParts | None = None) -> tuple[np.ndarray, dict]:
    """The relief composed as ``config`` says (:mod:`relief.core.compose`): persons cut by the
    frame sunk into the base, the heads around ``faces`` (boxes in pixels) emphasised, the
    face canvas's depth (:class:`relief.canvas.FaceCanvas`, if given) added, then the heights
    levelled against a high percentile. ``persons``: ``(H, W)`` instance ids, for each head's
    own person (its floor, ``config.head_share``). ``parts``: :func:`composition_parts` of
    these arguments, worked out beforehand (None: here). Returns the relief (any unit,
    background 0) and what was done, for the report."""
    parts = parts if parts is not None else composition_parts(mask, config, faces, canvas)
    record = {"frame_edges": config.frame_edges, "frame_fade": config.frame_fade,
              "face_emphasis": config.face_emphasis, "head_share": config.head_share, "face_depth": config.face_depth,
              "faces": len(faces),
              "faces_meshed": 0 if canvas is None else int(sum(canvas.found)),
              "face_depth_added": False, "scale_percentile": config.scale_percentile,
              "cut_by_frame": parts.cut_by_frame}
    if parts.frame is not None:
        height = sink_frame_edges(height, mask, fade_px=config.frame_fade * max(mask.shape), factor=parts.frame)
    if config.face_emphasis > 0 and len(faces):
        height = emphasise_faces(height, mask, faces, emphasis=config.face_emphasis, head_share=config.head_share,
                                 persons=persons)
    if config.face_depth > 0 and canvas is not None and record["faces_meshed"]:
        height = add_face_depth(height, mask, canvas.depth, canvas.covered, amount=config.face_depth,
                                face_px=parts.face_px, features=parts.face)
        record["face_depth_added"] = True
    if config.scale_percentile > 0:
        height = robust_level(height, mask, percentile=config.scale_percentile)
    return height, record


def _at_size(faces, canvas, instances: np.ndarray, mask: np.ndarray) -> tuple[list, object, np.ndarray]:
    """The faces (boxes in pixels), the face canvas (or None) and the ``(H, W)`` instance ids
    of a photo at the size of ``mask`` ``(h, w)``, the smaller one its relief was worked out
    at: boxes and the canvas's depths (pixels) scaled, the ids by nearest neighbour."""
    import cv2

    from relief.canvas import FaceCanvas

    rows, cols = mask.shape
    factor = cols / instances.shape[1]
    faces = [tuple(float(v) * factor for v in box) for box in faces]
    if canvas is not None:
        canvas = FaceCanvas(shrink_area(canvas.depth, (cols, rows)) * factor,
                            shrink_area(canvas.covered.astype(np.float32), (cols, rows)) > 0.5,
                            list(canvas.found), [points * factor for points in canvas.landmarks])
    ids = cv2.resize(np.asarray(instances, np.uint8), (cols, rows), interpolation=cv2.INTER_NEAREST)
    return faces, canvas, np.where(mask, ids, 0).astype(np.uint8)


# A photo is read ahead (PhotoRunner.read_ahead) only up to this size: a second one in
# memory beside the photo in hand, 12 bytes a pixel.
READ_AHEAD_PIXELS = 24_000_000


def _network_canvas(face, body) -> np.ndarray:
    """A conditioned SNet's ``(4, h, w)`` canvases at the body canvas's size (SNet never
    runs larger, :data:`relief.predict.MAX_STRUCTURE_SIDE`): the face canvas (``None``:
    none) shrunk to it, its depth scaled with the pixels."""
    rows, cols = body.depth.shape
    if face is None:
        face_depth, face_covered = np.zeros((rows, cols), np.float32), np.zeros((rows, cols), np.float32)
    elif face.depth.shape == (rows, cols):
        face_depth, face_covered = face.depth, face.covered
    else:
        face_depth = shrink_area(face.depth, (cols, rows)) * (cols / face.depth.shape[1])
        face_covered = shrink_area(face.covered.astype(np.float32), (cols, rows)) > 0.5
    return np.stack([face_depth, face_covered, body.depth, body.covered]).astype(np.float32)


class PhotoRunner:
    """The work on one photo file: read, mask, :func:`predict_relief`, write.

    Loads the networks once (and the automatic segmenter on first need, its log lines
    silenced unless ``verbose``).
    """

    def __init__(self, config: PredictConfig, *, verbose: bool = False):
        self.config, self.verbose = config, verbose
        # With mask_only no network runs, so none is loaded.
        self.networks = None if config.mask_only else load_networks(
            style=config.style, model=config.model, detail_model=config.detail_model, device=config.device)
        self._segmenter = None
        self._mesher = None
        self._poser = None
        # Threads beside the main one (relief): DNet's pass, the composition's parts and the
        # mask files, and the next photo's reading (read_ahead); shut down with the runner.
        self._threads = ThreadPoolExecutor(3, thread_name_prefix="beside")
        self._ahead: dict[str, Future] = {}
        # Closed with the runner too: the triangulation worker once started (triangulator).
        self._closing = []
        self._triangulator = None
        self._finalizer = close_with(self, self._closing, self._threads)

    def close(self) -> None:
        """Let go of the runner's threads and worker process now (done too when it is collected)."""
        self._finalizer()

    def read_ahead(self, photo_path: Path) -> None:
        """Start decoding ``photo_path`` beside the photo in hand (a batch's next photo, while
        this one's masks leave a core idle: a 12 MP JPEG's decoding, 0.35-0.45 s, is then off
        the batch's path); :meth:`relief` of it takes the decoded photo, or raises its error
        there. Two photos held at most (the one in hand and the next); JPEG and PNG files of at
        most :data:`READ_AHEAD_PIXELS` only (:func:`relief.photos.read_small_photo`)."""
        self._ahead[str(photo_path)] = self._threads.submit(read_small_photo, Path(photo_path), READ_AHEAD_PIXELS)
        while len(self._ahead) > 2:  # the oldest, never asked for, let go
            self._ahead.pop(next(iter(self._ahead))).cancel()

    def _read(self, photo_path: Path):
        """The photo, from :meth:`read_ahead` where it was read ahead, else read now."""
        ahead = self._ahead.pop(str(photo_path), None)
        photo = ahead.result() if ahead is not None else None
        return photo if photo is not None else read_photo(photo_path)

    def triangulator(self, options: ExportOptions):
        """The process that triangulates adaptive meshes beside the images
        (:class:`relief.triangulate.TriangulationWorker`), started on first need; None when
        ``options`` ask for no adaptive mesh."""
        wanted = options.adaptive_mesh
        if wanted and self._triangulator is None:
            from relief.triangulate import TriangulationWorker

            self._triangulator = TriangulationWorker()
            self._closing.append(self._triangulator)
        return self._triangulator if wanted else None

    def poser(self):
        """The pose model for the body canvas (:mod:`relief.canvas`), loaded on first need."""
        if self._poser is None:
            from relief.canvas import BodyPoser

            with third_party_quiet(self.verbose):
                self._poser = BodyPoser()
        return self._poser

    def mesher(self):
        """The face mesh for the face canvas (:mod:`relief.canvas`), loaded on first need."""
        if self._mesher is None:
            from relief.canvas import FaceMesher

            with third_party_quiet(self.verbose):
                self._mesher = FaceMesher()
        return self._mesher

    def canvases(self, rgb: np.ndarray, mask: np.ndarray, instances: np.ndarray):
        """The faces on the persons and the canvases of a photo (``(H, W, 3)`` float RGB, its
        ``(H, W)`` bool mask and uint8 instance ids): ``(faces, face canvas or None, the
        network's (4, h, w) canvases or None, their record for the run's JSON or None)``.

        Faces count on the persons only (a face on a poster or in a crowd the mask left out
        is not theirs). The canvases are drawn for an SNet that takes them and for the body
        volume. (The body canvas on a thread of its own beside the faces' steps gained 0.92x
        on the example portrait and nothing on a street photo, on 2 cores: not kept.)"""
        wants_canvases = needs_canvas(self.networks.snet) or self.config.body_volume > 0
        faces, canvas = [], None
        if self.config.face_emphasis > 0 or self.config.face_depth > 0 or wants_canvases:
            rows, cols = mask.shape

            def on_person(box) -> bool:
                row, col = np.clip((box[1] + box[3]) / 2, 0, rows - 1), np.clip((box[0] + box[2]) / 2, 0, cols - 1)
                return bool(mask[int(row), int(col)])

            faces = [box for box in self.segmenter().faces(rgb) if on_person(box)]
            if (self.config.face_depth > 0 or wants_canvases) and faces:
                with third_party_quiet(self.verbose):
                    canvas = self.mesher().canvas(rgb, faces)
        if not wants_canvases:
            return faces, canvas, None, None
        with third_party_quiet(self.verbose):
            body = self.poser().canvas(rgb, instances, side=MAX_STRUCTURE_SIDE)
        # The faces' and the bodies' canvases (relief.canvas), at SNet's size at most.
        record = {"faces_meshed": 0 if canvas is None else int(sum(canvas.found)),
                  "bodies_found": int(sum(body.found.values())), "order": body.order}
        return faces, canvas, _network_canvas(canvas, body), record

    @property
    def model_id(self) -> dict | None:
        return None if self.networks is None else self.networks.model_id

    def segmenter(self) -> PersonSegmenter:
        if self._segmenter is None:
            with third_party_quiet(self.verbose):
                self._segmenter = PersonSegmenter(verbose=self.verbose)
        return self._segmenter

    def run(self, photo_path: Path, out_dir: Path) -> PhotoResult:
        """Relief of one photo, written to ``out_dir`` with its report; InputError for a bad photo or mask."""
        result, relief = self.relief(photo_path, out_dir)
        if relief is not None:
            self.export(result, relief, out_dir, photo_path.stem)
        self.write_report(result, out_dir)
        return result

    def relief(self, photo_path: Path, out_dir: Path, *, persons: tuple[int, ...] | None = None
               ) -> tuple[PhotoResult, np.ndarray | None]:
        """Read, mask (written to ``out_dir``) and predict one photo: its result so far and its
        ``(H, W)`` relief (None with ``mask_only``). ``persons`` overrides the config's."""
        persons = persons if persons is not None else self.config.persons
        result = PhotoResult(photo=str(photo_path))
        started = time.perf_counter()
        if not self.config.mask_only:
            self.triangulator(self.config.export)  # the first photo's worker starts beside its mask
        photo = self._read(photo_path)
        result.seconds["read"] = time.perf_counter() - started
        rows, cols = photo.rgb.shape[:2]
        result.size = (cols, rows)

        started = time.perf_counter()
        sidecar = find_sidecar(photo_path, self.config.mask_dir, out_dir)
        instances, result.mask_source = choose_mask(photo_path, photo.rgb, photo.alpha, sidecar=sidecar,
                                                    segmenter_factory=self.segmenter)
        result.persons_found = int(instances.max())
        if persons:
            instances = keep_persons(instances, persons, photo_path)
        result.persons_kept = ids_present(instances)
        mask = instances > 0
        result.warnings += mask_warnings(mask)
        mask_file = out_dir / f"{photo_path.stem}{MASK_SUFFIX}"
        result.instances_file = str(out_dir / f"{photo_path.stem}{INSTANCES_SUFFIX}")
        own_mask = not (sidecar is not None and _same_file(sidecar, mask_file))
        if not own_mask:
            if persons:
                raise InputError(f"{photo_path}: --persons would overwrite its mask {sidecar} with the chosen "
                                 "persons; choose another --out")
            result.mask_file = str(sidecar)  # the user's mask is the mask used: never overwritten

        # Copies of their own (a few milliseconds), whatever the steps below do with theirs.
        grey, ids = mask.astype(np.float32), instances.copy()

        def write_masks() -> None:
            if own_mask:
                write_grey_png(mask_file, grey)
                result.mask_file, result.mask_sha256 = str(mask_file), sha256_of(mask_file)
            write_instances_png(result.instances_file, ids)

        # The mask files are written on a thread beside the rest of the photo's work (their
        # PNG encoding, 20-40 ms at 1024 px, held up everything after the mask), and waited
        # for before the photo's result is returned or its error raised. In this context, so
        # that a photo that fails removes them with its other files (relief.atomic).
        writing = self._threads.submit(contextvars.copy_context().run, write_masks)
        result.seconds["mask"] = time.perf_counter() - started
        try:
            if self.config.mask_only:
                return result, None
            return self._predicted(result, photo, mask, instances)
        finally:
            writing.result()

    def _predicted(self, result: PhotoResult, photo, mask: np.ndarray, instances: np.ndarray
                   ) -> tuple[PhotoResult, np.ndarray]:
        """:meth:`relief` after the mask: the canvases, the networks and the composition."""
        started = time.perf_counter()
        # DNet reads neither canvas: it runs on a thread beside them (their pose and face
        # models leave a core idle), and beside SNet after them, its own seconds as
        # "detail"; predict_relief's wait for it counts in "network", so that the steps
        # still add up to the whole.
        work = working_copy(photo.rgb, mask)  # a 12 MP photo's 4 MP copy, made once for both passes

        def timed_detail():
            begun = time.perf_counter()
            try:
                return detail_pass(*work, networks=self.networks, structure_size=self.config.structure_size)
            finally:
                result.seconds["detail"] = time.perf_counter() - begun

        detail = self._threads.submit(timed_detail)
        faces, canvas, network_canvas, canvas_record = self.canvases(photo.rgb, mask, instances)
        # A photo larger than DNet's working size is composed at that size too (every step of
        # the composition is smooth at that scale) and enlarged after it: 12 MP, a third of the pixels.
        at_work = (faces, canvas, instances) if work[1].shape == mask.shape else \
            _at_size(faces, canvas, instances, work[1])

        def timed_parts():
            begun = time.perf_counter()
            try:
                return composition_parts(work[1], self.config, *at_work[:2])
            finally:
                result.seconds["composition_parts"] = time.perf_counter() - begun

        # What the composition reads besides the height, on a thread of its own beside DNet's,
        # SNet and the stand (its seconds as "composition_parts"; any wait in "composition"):
        # after DNet on DNet's thread, the main thread waited for it with a core idle.
        parts = self._threads.submit(timed_parts)
        result.seconds["canvases"] = time.perf_counter() - started

        prediction = predict_relief(photo.rgb, mask, networks=self.networks, structure_size=self.config.structure_size,
                                    detail_weight=self.config.detail_weight, canvas=network_canvas,
                                    body_volume=self.config.body_volume,
                                    instances=None if self.config.one_pass else instances, full_size=False,
                                    mirror=self.config.mirror,
                                    detail=detail, work=work)
        result.structure_size, result.used_detail = prediction.structure_size, prediction.used_detail
        result.person_crops = prediction.person_crops
        result.seconds.update(prediction.seconds)
        started = time.perf_counter()
        if prediction.mask.shape == work[1].shape:
            relief, result.composition = compose(prediction.height, prediction.mask, self.config, *at_work,
                                                 parts=parts.result())
        else:  # a prediction enlarged to the photo's size (predict_relief's full_size) is composed there
            relief, result.composition = compose(prediction.height, mask, self.config, faces, canvas, instances)
        if relief.shape != mask.shape:
            relief = enlarge_relief(relief, prediction.mask, mask)
        if canvas_record is not None:
            result.composition["network_canvases"] = canvas_record
        result.composition["body_volume"] = self.config.body_volume
        result.composition["body_volume_added"] = prediction.body_volume_added
        result.seconds["composition"] = time.perf_counter() - started
        return result, relief

    def export(self, result: PhotoResult, relief: np.ndarray, out_dir: Path, stem: str,
               options: ExportOptions | None = None) -> None:
        """Write ``relief`` in the configured formats (or ``options``') and record it in ``result``."""
        started = time.perf_counter()
        options = options or self.config.export
        result.export = export_relief(relief, out_dir, stem, options, triangulator=self.triangulator(options))
        result.seconds["export"] = time.perf_counter() - started
        result.warnings += draft_warnings(result.export, options)

    def report(self, result: PhotoResult) -> dict:
        """The photo's JSON report: its result, the model and the version."""
        return {**asdict(result), "model": self.model_id, "version": __version__}

    def write_report(self, result: PhotoResult, out_dir: Path) -> Path:
        """``<out>/<stem>.json``, written atomically."""
        path = out_dir / f"{Path(result.photo).stem}.json"
        write_bytes_atomic(path, json.dumps(self.report(result), indent=2, default=str).encode())
        return path


"""Every real photo the project may use through relief-predict, before and after the
composition (issue 24), as a sheet and as figures.

Photos: the example portrait (examples/photos/grace_hopper.jpg), scikit-image's astronaut
and cameraman and, where Debian's opencv-doc is installed, OpenCV's sample photos of people and frames of
its pedestrian video (research-only terms: looked at here, never shipped), plus any paths
given. "Before" is relief-predict with the composition off (``--frame-edges keep --face-emphasis 0
--scale-percentile 0 --edge-angle 0``, the behaviour before issue 24); "after" its defaults.

The sheet (``--out``): per photo and setting, the exported relief lit from the left, the
right and the top (raking light, 20 degrees), and an oblique 3D view. Figures per photo:

- top at frame: the share of the highest 5% of the relief within 2% of the frame's edge
  (goal: under 5%);
- heads: each face's (the face detector's box on the person) median height as a share of
  the relief's 95th percentile (goal: at least 0.5 for every unoccluded head);
- roughness: the outline's length against the length of the outline of the mask blurred by
  a Gaussian of 3 px (goal: at most 1.08);
- steepest outline slope: the highest slope on the outline's pixels, degrees (goal: at most
  the edge angle, nowhere vertical);
- faces (issue 25): the mean slope inside each face box, and the correlation of the relief
  with the face canvas there (both high-passed: the nose, eye sockets and mouth count, the
  head's dome not);
- depth order: of the pairs of persons that touch, how many stand as the body canvas orders
  them (the nearer one higher along their shared outline).

A fifth column shows the canvases the detectors give the photo: the body canvas's nearness
(nearer brighter), the face canvas's where it has a face.

With ``--mirror``, "before" runs SNet once (``--no-mirror``), "after" the defaults (SNet
averaged over the photo and its mirror image).

With ``--model PATH``, "before" is the shipped model and "after" that SNet (v2 beside a v3
candidate), both with every default.

    python benchmarks/real_photos.py [MORE PHOTOS] [--out docs/images/real-photos.png] [--shippable]
                                     [--faces | --heads | --mirror | --model SNET.safetensors]
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from relief.core import shade
from relief.io import read_exr
from relief.pipeline import PhotoRunner
from relief.predict import PredictConfig
from relief.sheets import contact_sheet

ROOT = Path(__file__).resolve().parents[1]
OPENCV = Path("/usr/share/doc/opencv-doc/examples/data")
# left01 and left06: a man at his desk holding a calibration board, in front of his face and
# beside it (the camera-calibration samples).
OPENCV_PHOTOS = ("basketball1.png", "basketball2.png", "messi5.jpg", "left01.jpg", "left06.jpg")
VIDEO_FRAMES = (100, 400, 700)
VIEW_SIDE = 360
SHIPPED_DNET = ROOT / "relief" / "models" / "default" / "dnet.safetensors"


def real_photos(folder: Path, extra: list[str], *, opencv: bool = True) -> list[Path]:
    """The photos as files (the astronaut and the video frames written to ``folder``);
    OpenCV's only with ``opencv``."""
    import skimage.data

    photos = [ROOT / "examples" / "photos" / "grace_hopper.jpg"]
    astronaut = folder / "astronaut.png"
    Image.fromarray(skimage.data.astronaut()).save(astronaut)
    photos.append(astronaut)
    cameraman = folder / "cameraman.png"  # scikit-image's other photo of a person
    Image.fromarray(skimage.data.camera()).convert("RGB").save(cameraman)
    photos.append(cameraman)
    photos += [OPENCV / name for name in OPENCV_PHOTOS if opencv and (OPENCV / name).exists()]
    if opencv and (OPENCV / "vtest.avi").exists():
        import cv2

        video = cv2.VideoCapture(str(OPENCV / "vtest.avi"))
        for frame in VIDEO_FRAMES:
            video.set(cv2.CAP_PROP_POS_FRAMES, frame)
            ok, image = video.read()
            if ok:
                path = folder / f"vtest-{frame}.png"
                Image.fromarray(image[..., ::-1]).save(path)
                photos.append(path)
    return photos + [Path(p) for p in extra]


def figures(heights_mm: np.ndarray, pixel_mm: float, faces: list) -> dict:
    """The four figures of the module doc for one exported relief (millimetres)."""
    from scipy.ndimage import binary_erosion, gaussian_filter

    mask = heights_mm > 0
    rows, cols = mask.shape
    top = mask & (heights_mm >= np.percentile(heights_mm[mask], 95))
    band = np.zeros(mask.shape, bool)
    b = max(1, round(0.02 * max(rows, cols)))
    band[:b] = band[-b:] = band[:, :b] = band[:, -b:] = True
    p95 = float(np.percentile(heights_mm[mask], 95))
    heads = []
    for x0, y0, x1, y1 in faces:
        box = np.zeros(mask.shape, bool)
        box[max(0, int(y0)):int(y1), max(0, int(x0)):int(x1)] = True
        if (box & mask).sum() > 0.3 * box.sum():
            heads.append(round(float(np.median(heights_mm[box & mask])) / p95, 2))

    def length(m):
        return float((m & ~binary_erosion(m)).sum())

    smooth = gaussian_filter(mask.astype(np.float32), 3.0) > 0.5
    outline = mask & ~binary_erosion(mask)
    gy, gx = np.gradient(heights_mm, pixel_mm)
    steepest = float(np.degrees(np.arctan(np.hypot(gx, gy)[outline].max()))) if outline.any() else 0.0
    return {"top_at_frame": float((top & band).sum() / max(top.sum(), 1)), "heads": heads,
            "roughness": length(mask) / max(length(smooth), 1.0), "steepest_outline_deg": steepest}


def raking(heights_mm: np.ndarray, pixel_mm: float, azimuth: float) -> np.ndarray:
    return shade(heights_mm, pixel_size=pixel_mm, azimuth_deg=azimuth, elevation_deg=20.0)


def oblique(heights_mm: np.ndarray, pixel_mm: float, tilt_deg: float = 55.0) -> np.ndarray:
    """The relief seen from below its front at ``tilt_deg`` from straight on, shaded: each
    pixel projected by its height, the nearest kept (a z-buffer)."""
    rows, cols = heights_mm.shape
    brightness = shade(heights_mm, pixel_size=pixel_mm, azimuth_deg=315.0, elevation_deg=35.0)
    tilt = np.radians(tilt_deg)
    y, x = np.mgrid[:rows, :cols].astype(np.float64)
    z = heights_mm / pixel_mm
    screen_y = y * np.cos(tilt) - z * np.sin(tilt)
    nearness = y * np.sin(tilt) + z * np.cos(tilt)
    screen_y -= screen_y.min()
    out_rows = int(np.ceil(screen_y.max())) + 1
    sy, sx = np.rint(screen_y).astype(int).ravel(), x.astype(int).ravel()
    buffer = np.full((out_rows, cols), -np.inf)
    np.maximum.at(buffer, (sy, sx), nearness.ravel())
    image = np.full((out_rows, cols), 0.15)
    front = nearness.ravel() >= buffer[sy, sx]
    image[sy[front], sx[front]] = brightness.ravel()[front]
    return image


def _fit(image: np.ndarray, side: int = VIEW_SIDE) -> np.ndarray:
    grey = (np.clip(image, 0, 1) * 255).astype(np.uint8)
    scale = side / max(grey.shape)
    size = (max(1, round(grey.shape[1] * scale)), max(1, round(grey.shape[0] * scale)))
    return np.asarray(Image.fromarray(grey).resize(size, Image.Resampling.BOX))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("photos", nargs="*")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "real-photos.png")
    parser.add_argument("--shippable", action="store_true",
                        help="only the photos whose licence lets the sheet be published (not OpenCV's)")
    parser.add_argument("--faces", action="store_true",
                        help="before: without the face canvas's depth (--face-depth 0), the rest as after")
    parser.add_argument("--heads", action="store_true",
                        help="before: without the heads' floor (--head-share 0), the rest as after")
    parser.add_argument("--mirror", action="store_true",
                        help="before: SNet once (--no-mirror), the rest as after")
    parser.add_argument("--model", type=Path,
                        help="before: the shipped model; after: this SNet model file (with the shipped DNet), "
                             "every other setting the defaults in both")
    args = parser.parse_args()
    after = PredictConfig()
    if args.model:
        before = after
        after = replace(after, model=str(args.model), detail_model=str(SHIPPED_DNET))
    else:
        before = replace(after, face_depth=0.0) if args.faces else replace(after, head_share=0.0) if args.heads \
            else replace(after, mirror=False) if args.mirror else replace(
            after, frame_edges="keep", scale_percentile=0.0, face_emphasis=0.0, face_depth=0.0,
            export=replace(after.export, edge_angle_deg=0.0))
    runners = {"before": PhotoRunner(before), "after": PhotoRunner(after)}
    if not args.model:
        runners["after"].networks = runners["before"].networks  # the same networks, loaded once
    rows, labels = [], []
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        photos = real_photos(folder, args.photos, opencv=not args.shippable)
        faces_of, canvas_of, body_of = {}, {}, {}
        for photo in photos:
            for name, runner in runners.items():
                out = folder / name
                out.mkdir(exist_ok=True)
                result, relief = runner.relief(photo, out)
                options = replace(runner.config.export, formats=("exr",))
                runner.export(result, relief, out, photo.stem, options)
                heights = read_exr(out / f"{photo.stem}.relief.exr")[0]["Y"].astype(np.float64)
                pixel_mm = result.export.width_mm / (heights.shape[1] - 1)
                if photo not in faces_of:
                    faces_of[photo] = _faces(runner, photo)
                    canvas_of[photo] = _canvas(runners["after"], photo, faces_of[photo])
                f = figures(heights, pixel_mm, faces_of[photo])
                f.update(face_figures(heights, pixel_mm, faces_of[photo], canvas_of[photo]))
                instances = np.asarray(Image.open(result.instances_file))
                if photo not in body_of:
                    body_of[photo] = _body(runners["after"], photo, instances)
                f["order"] = depth_order(heights, instances, body_of[photo].order)
                print(f"{photo.name}, {name}: top at frame {100 * f['top_at_frame']:.1f}% (goal < 5%), heads "
                      f"{f['heads']} of the 95th percentile (goal >= 0.5), roughness {f['roughness']:.3f} "
                      f"(goal <= 1.08), steepest outline {f['steepest_outline_deg']:.0f} degrees (goal <= "
                      f"{after.export.edge_angle_deg:.0f}); faces meshed {f['faces_meshed']}, slope in face boxes "
                      f"{f['face_slope_deg']} degrees, correlation with the face canvas {f['canvas_correlation']}; "
                      f"depth order as the body canvas in {f['order'][0]} of {f['order'][1]} touching pairs")
                rows.append([_fit(raking(heights, pixel_mm, a)) for a in (180.0, 0.0, 90.0)]
                            + [_fit(oblique(heights, pixel_mm)), _fit(canvas_view(body_of[photo], canvas_of[photo]))])
                labels.append(f"{photo.name}, {name}: top at frame {100 * f['top_at_frame']:.0f}%, heads "
                              f"{f['heads']}, roughness {f['roughness']:.2f}, steepest "
                              f"{f['steepest_outline_deg']:.0f} deg, face slope {f['face_slope_deg']}, "
                              f"canvas corr. {f['canvas_correlation']}, order {f['order'][0]}/{f['order'][1]}")
    contact_sheet(rows, labels, args.out, cell=(VIEW_SIDE, VIEW_SIDE),
                  columns=["light from the left", "from the right", "from the top", "oblique", "canvases"])
    print(args.out)


def face_figures(heights_mm: np.ndarray, pixel_mm: float, faces: list, canvas) -> dict:
    """Figures without ground truth on the faces: the mean slope (degrees) inside each face
    box on a person, and the correlation of the relief's heights with the face canvas's
    depth where the canvas has a face (both high-passed over a tenth of the face, so that the
    head's dome does not count: the nose, eye sockets and mouth do)."""
    from scipy.ndimage import gaussian_filter

    mask = heights_mm > 0
    gy, gx = np.gradient(heights_mm, pixel_mm)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    slopes, correlations = [], []
    for x0, y0, x1, y1 in faces:
        box = np.zeros(mask.shape, bool)
        box[max(0, int(y0)):int(y1), max(0, int(x0)):int(x1)] = True
        if (box & mask).sum() > 0.3 * box.sum():
            slopes.append(round(float(slope[box & mask].mean()), 1))
            region = box & canvas.covered & mask
            if region.sum() > 50:
                sigma = 0.1 * max(x1 - x0, y1 - y0)
                ours = heights_mm - gaussian_filter(heights_mm, sigma)
                theirs = canvas.depth - gaussian_filter(canvas.depth, sigma)
                correlations.append(round(float(np.corrcoef(ours[region], theirs[region])[0, 1]), 2))
    return {"faces_meshed": int(sum(canvas.found)), "face_slope_deg": slopes, "canvas_correlation": correlations}


def depth_order(heights_mm: np.ndarray, instances: np.ndarray, order: list[int]) -> tuple[int, int]:
    """Of the pairs of persons in ``order`` (the body canvas's, nearest first) whose outlines
    touch, how many have the nearer one higher: the median height within 4 px of the shared
    outline on each side. Returns (agreeing pairs, touching pairs)."""
    from scipy.ndimage import binary_dilation

    agree = pairs = 0
    for i, near in enumerate(order):
        for far in order[i + 1:]:
            a, b = instances == near, instances == far
            a_band, b_band = a & binary_dilation(b, iterations=4), b & binary_dilation(a, iterations=4)
            if a_band.sum() < 10 or b_band.sum() < 10:
                continue
            pairs += 1
            agree += bool(np.median(heights_mm[a_band]) > np.median(heights_mm[b_band]))
    return agree, pairs


def canvas_view(body, face) -> np.ndarray:
    """The canvases as one grey image: the bodies' nearness stretched together to [0.2, 0.9]
    (nearer brighter), the face canvas's (its own range) where it has a face, black elsewhere."""
    image = np.zeros(body.depth.shape, np.float64)
    for depth, covered in ((body.depth, body.covered), (face.depth, face.covered)):
        if covered.any():
            low, high = np.percentile(depth[covered], (2, 98))
            image[covered] = 0.2 + 0.7 * np.clip((depth[covered] - low) / max(high - low, 1e-6), 0, 1)
    return image


def _body(runner: PhotoRunner, photo: Path, instances: np.ndarray):
    from relief.photos import read_photo

    return runner.poser().canvas(read_photo(photo).rgb, instances.astype(np.int64))


def _canvas(runner: PhotoRunner, photo: Path, faces: list):
    from relief.photos import read_photo

    return runner.mesher().canvas(read_photo(photo).rgb, faces)


def _faces(runner: PhotoRunner, photo: Path) -> list:
    """The face detector's boxes on the photo, in its pixels."""
    from relief.core.resample import detector_copy
    from relief.photos import read_photo

    rgb = read_photo(photo).rgb
    work, factor = detector_copy(rgb, 768)
    boxes = runner.segmenter()._detectors.faces(work)
    return [tuple(v / factor for v in box) for box in boxes]


if __name__ == "__main__":
    main()

"""Relief quality against the reference the losses define, for the model and for baselines.

For each held-out synthetic photo the reference is the relief reconstructed from Phi1 of the
true height gradient (background held at 0): what a perfect SNet would give. Metrics, on
gradients in pixel units (normals ``(-gx, -gy, 1)``):

- inside the mask: mean angular error of the normals (degrees), mean gradient L1 error, and
  the share of pixels whose normal is within 10 degrees;
- structure, the things a smooth pillow lacks: the SSIM of the shaded relief against the
  shaded reference under three lights (upper left, upper right, below), averaged over the
  mask, and the correlation of band-passed heights (difference of Gaussians of 1 and 4
  pixels: limbs, faces and garment edges, not the body's overall bulge) inside the mask;
- outside the mask: mean gradient magnitude (a flat background scores 0).

Baselines: ``luminance`` (the photo's luminance as height over the whole picture, what CNC
photo-to-relief tools do) and ``dome`` (the mask inflated into a smooth dome: the silhouette
alone), each twice: at the height scale that best fits the very photo it is scored on
(``best``, which no real baseline could know) and at one ``global`` scale fitted on the
photos of the other scenes; and ``oracle`` (the reference itself). The model gets no scale.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from relief.core import dome_height, edge_domain, gradient, integrate_poisson_masked, luminance, phi1, shade

METRICS = ("angular_error_deg", "gradient_l1", "within_10deg", "shaded_ssim", "bandpass_corr", "background_gradient")
BASELINES = ("luminance", "dome")
SSIM_LIGHTS_DEG = (315.0, 45.0, 180.0)  # azimuths, clockwise from the picture's top
BAND_SIGMAS_PX = (1.0, 4.0)


def reference_relief(height: np.ndarray, mask: np.ndarray, alpha: float) -> np.ndarray:
    """The target relief: Phi1 of the true height's gradient, integrated with the background at 0."""
    return integrate_poisson_masked(*phi1(*gradient(height), alpha), mask, rtol=1e-5)


def luminance_height(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of an sRGB photo in [0, 1], over the whole picture."""
    return luminance(rgb)


def baseline_candidates(rgb: np.ndarray, mask: np.ndarray) -> dict[str, np.ndarray]:
    """The baselines' reliefs of one photo before scaling."""
    return {"luminance": luminance_height(rgb), "dome": dome_height(mask)}


def scale_terms(candidate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """``(sum c.r, sum c.c)`` over the mask of the gradients: the least-squares scale of
    ``candidate`` onto ``reference`` is their ratio, and sums of them fit one scale to many photos."""
    cx, cy = gradient(candidate)
    rx, ry = gradient(reference)
    return float(np.sum((cx * rx + cy * ry)[mask])), float(np.sum((cx**2 + cy**2)[mask]))


def best_scale(candidate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """The scale ``s`` minimising ``sum over the mask of |s grad(candidate) - grad(reference)|^2``."""
    numerator, denominator = scale_terms(candidate, reference, mask)
    return numerator / denominator if denominator > 0 else 0.0


def metrics(prediction: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """The metrics of one prediction against the reference; see the module doc."""
    px, py = gradient(prediction)
    rx, ry = gradient(reference)
    pn = np.stack([-px, -py, np.ones_like(px)], axis=-1)
    rn = np.stack([-rx, -ry, np.ones_like(rx)], axis=-1)
    cos = np.sum(pn * rn, axis=-1) / (np.linalg.norm(pn, axis=-1) * np.linalg.norm(rn, axis=-1))
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    ex, ey = edge_domain(mask)
    outside_edges = ~mask & ~ex & ~ey  # background pixels whose two forward edges stay in the background
    magnitude = np.hypot(px, py)
    return {
        "angular_error_deg": float(angle[mask].mean()),
        "gradient_l1": float((np.abs(px - rx) + np.abs(py - ry))[mask].mean()),
        "within_10deg": float((angle[mask] < 10.0).mean()),
        "shaded_ssim": shaded_ssim(prediction, reference, mask),
        "bandpass_corr": bandpass_correlation(prediction, reference, mask),
        "background_gradient": float(magnitude[outside_edges].mean()) if outside_edges.any() else 0.0,
    }


def shaded_ssim(prediction: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """SSIM of the shaded prediction against the shaded reference (scikit-image's, 7-pixel
    window), averaged over the mask and the three lights of :data:`SSIM_LIGHTS_DEG`."""
    from skimage.metrics import structural_similarity

    scores = []
    for azimuth in SSIM_LIGHTS_DEG:
        _, local = structural_similarity(shade(prediction, azimuth_deg=azimuth), shade(reference, azimuth_deg=azimuth),
                                         data_range=1.0, full=True)
        scores.append(float(local[mask].mean()))
    return float(np.mean(scores))


def bandpass_correlation(prediction: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Pearson correlation inside the mask of the heights' difference of Gaussians
    (:data:`BAND_SIGMAS_PX`); 0 when either band is flat there."""
    fine, coarse = BAND_SIGMAS_PX

    def band(height):
        height = np.asarray(height, dtype=np.float64)
        return (gaussian_filter(height, fine) - gaussian_filter(height, coarse))[mask]

    a, b = band(prediction), band(reference)
    a, b = a - a.mean(), b - b.mean()
    denominator = float(np.sqrt(np.sum(a * a) * np.sum(b * b)))
    return float(np.sum(a * b) / denominator) if denominator > 0 else 0.0


def baselines(rgb: np.ndarray, mask: np.ndarray, reference: np.ndarray,
              global_scales: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """The baseline reliefs of one photo: ``<name> (best)`` at the scale fitting this photo,
    ``<name> (global)`` at ``global_scales[name]`` when given, and ``oracle``."""
    out = {}
    for name, candidate in baseline_candidates(rgb, mask).items():
        out[f"{name} (best)"] = candidate * best_scale(candidate, reference, mask)
        if global_scales is not None:
            out[f"{name} (global)"] = candidate * global_scales[name]
    out["oracle"] = reference
    return out


def leave_one_out_scales(terms: dict, group) -> dict[str, float]:
    """Per baseline, the least-squares scale over every group's photos but ``group``'s.

    Args:
        terms: ``{group: {baseline: [numerator, denominator]}}`` summed per group (scene).
        group: the group whose photos are scored; with no other group, all are used.
    """
    others = [g for g in terms if g != group] or list(terms)
    scales = {}
    for name in BASELINES:
        numerator = sum(terms[g][name][0] for g in others)
        denominator = sum(terms[g][name][1] for g in others)
        scales[name] = numerator / denominator if denominator > 0 else 0.0
    return scales


def summarise(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Mean of every metric per method over the per-photo rows ``{method: metrics}``."""
    methods = rows[0].keys()
    return {m: {k: float(np.mean([r[m][k] for r in rows])) for k in METRICS} for m in methods}


def markdown_table(summary: dict[str, dict[str, float]], count: int, title: str | None = None) -> str:
    lines = [title or f"Relief quality on {count} held-out photos (lower is better for errors, higher for "
             "within 10 deg, SSIM and correlation).", "",
             "| method | angular error (deg) | gradient L1 | within 10 deg | shaded SSIM | band-pass corr. | "
             "background gradient |",
             "|---|---|---|---|---|---|---|"]
    for method, values in sorted(summary.items(), key=lambda item: item[1]["angular_error_deg"]):
        lines.append(f"| {method} | {values['angular_error_deg']:.2f} | {values['gradient_l1']:.4f} | "
                     f"{100 * values['within_10deg']:.1f}% | {values['shaded_ssim']:.3f} | "
                     f"{values['bandpass_corr']:.3f} | {values['background_gradient']:.4f} |")
    return "\n".join(lines) + "\n"

"""Relief quality against the reference the losses define, for the model and for baselines.

For each held-out synthetic photo the reference is the relief reconstructed from Phi1 of the
true height gradient (background held at 0): what a perfect SNet would give. Metrics, on
gradients in pixel units (normals ``(-gx, -gy, 1)``):

- inside the mask: mean angular error of the normals (degrees), mean gradient L1 error, and
  the share of pixels whose normal is within 10 degrees;
- outside the mask: mean gradient magnitude (a flat background scores 0).

Baselines: ``luminance`` (the photo's luminance as height over the whole picture, what CNC
photo-to-relief tools do), ``dome`` (the mask inflated into a smooth dome: the silhouette
alone), each at its best-fitting height scale, and ``oracle`` (the reference itself).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from relief.core import edge_domain, gradient, integrate_poisson_masked, luminance, phi1

METRICS = ("angular_error_deg", "gradient_l1", "within_10deg", "background_gradient")


def reference_relief(height: np.ndarray, mask: np.ndarray, alpha: float) -> np.ndarray:
    """The target relief: Phi1 of the true height's gradient, integrated with the background at 0."""
    return integrate_poisson_masked(*phi1(*gradient(height), alpha), mask, rtol=1e-5)


def luminance_height(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luminance of an sRGB photo in [0, 1], over the whole picture."""
    return luminance(rgb)


def dome_height(mask: np.ndarray) -> np.ndarray:
    """The silhouette inflated: ``sqrt(distance to the outline)`` inside, 0 outside."""
    return np.sqrt(distance_transform_edt(mask))


def best_scale(candidate: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """The scale ``s`` minimising ``sum over the mask of |s grad(candidate) - grad(reference)|^2``."""
    cx, cy = gradient(candidate)
    rx, ry = gradient(reference)
    denominator = float(np.sum((cx**2 + cy**2)[mask]))
    return float(np.sum((cx * rx + cy * ry)[mask]) / denominator) if denominator > 0 else 0.0


def metrics(prediction: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """The four metrics of one prediction against the reference; see the module doc."""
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
        "background_gradient": float(magnitude[outside_edges].mean()) if outside_edges.any() else 0.0,
    }


def baselines(rgb: np.ndarray, mask: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """The baseline reliefs of one photo, each at its best-fitting scale."""
    out = {}
    for name, candidate in (("luminance", luminance_height(rgb)), ("dome", dome_height(mask))):
        out[name] = candidate * best_scale(candidate, reference, mask)
    out["oracle"] = reference
    return out


def summarise(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Mean of every metric per method over the per-photo rows ``{method: metrics}``."""
    methods = rows[0].keys()
    return {m: {k: float(np.mean([r[m][k] for r in rows])) for k in METRICS} for m in methods}


def markdown_table(summary: dict[str, dict[str, float]], count: int) -> str:
    lines = [f"Relief quality on {count} held-out photos (lower is better but for within 10 deg).", "",
             "| method | angular error (deg) | gradient L1 | within 10 deg | background gradient |",
             "|---|---|---|---|---|"]
    for method, values in sorted(summary.items(), key=lambda item: item[1]["angular_error_deg"]):
        lines.append(f"| {method} | {values['angular_error_deg']:.2f} | {values['gradient_l1']:.4f} | "
                     f"{100 * values['within_10deg']:.1f}% | {values['background_gradient']:.4f} |")
    return "\n".join(lines) + "\n"

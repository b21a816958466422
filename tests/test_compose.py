"""The relief's composition (relief.core.compose and its place in relief-predict): frame
edges, a robust scale, a drafted outline; each option validated before work."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from relief.core.compose import (
    draft_edges,
    emphasise_faces,
    frame_cut,
    frame_weight,
    robust_level,
    sink_frame_edges,
)

ROOT = Path(__file__).resolve().parents[1]
PREDICT = str(Path(sys.executable).with_name("relief-predict"))


def _bust(rows=120, cols=100):
    """A head and shoulders cut by the bottom edge, its height ramping up to the frame (as an
    integration with no background below does)."""
    y, x = np.mgrid[:rows, :cols].astype(float)
    head = ((x - 50) / 18) ** 2 + ((y - 35) / 22) ** 2 < 1
    body = (y > 60) & (np.abs(x - 50) < 42 - 0.2 * (120 - y))
    mask = head | body
    dome = np.sqrt(np.clip(1 - ((x - 50) / 45) ** 2, 0, 1))
    height = np.where(mask, 3 * dome + 0.06 * y, 0.0)  # the ramp: higher towards the bottom edge
    return height, mask


def _top_share_at_frame(height, mask, share=0.02):
    top = mask & (height >= np.percentile(height[mask], 95))
    band = np.zeros(mask.shape, bool)
    b = max(1, round(share * max(mask.shape)))
    band[:b] = band[-b:] = band[:, :b] = band[:, -b:] = True
    return (top & band).sum() / top.sum()


def test_a_person_cut_by_the_frame_does_not_reach_the_top_at_the_frame():
    height, mask = _bust()
    assert frame_cut(mask).any()
    assert _top_share_at_frame(height, mask) > 0.2  # the ramp: the top lies at the bottom edge
    sunk = sink_frame_edges(height, mask, fade_px=3)
    assert _top_share_at_frame(sunk, mask) < 0.05
    assert sunk[-1].max() == 0.0 and (sunk >= 0).all() and (sunk[~mask] == 0).all()
    # The head, far from the cut, keeps most of its height; the cut chest sinks.
    head = mask[:60]
    assert np.median(sunk[:60][head]) > 0.8 * np.median(height[:60][head])
    assert np.median(sunk[100:][mask[100:]]) < 0.5 * np.median(height[100:][mask[100:]])


def test_the_frame_weight_is_smooth_from_the_cut_to_the_outline():
    _, mask = _bust()
    weight = frame_weight(mask)
    assert weight[-1][mask[-1]].max() < 0.05 and weight[20, 50] > 0.95
    column = weight[62:, 50]
    assert (np.diff(column) <= 1e-6).all()  # falling steadily towards the cut edge
    free = np.zeros((30, 30), bool)
    free[5:25, 5:25] = True
    assert (frame_weight(free) == free).all() and (sink_frame_edges(free * 2.0, free, fade_px=3) == free * 2.0).all()


def test_the_fade_into_the_base_is_the_smooth_step_of_the_distance_to_the_cut():
    from scipy.ndimage import distance_transform_edt

    from relief.core.compose import _smooth_step_from

    # Cut along the bottom and the left edges: the step is computed on their box alone.
    cut = np.zeros((90, 70), bool)
    cut[-1, 20:50] = True
    cut[60:80, 0] = True
    t = np.clip(distance_transform_edt(~cut) / 12.0, 0.0, 1.0)
    np.testing.assert_allclose(_smooth_step_from(cut, 12.0), t * t * (3 - 2 * t), atol=1e-6)


def test_a_one_pixel_spike_does_not_change_the_scale():
    y, x = np.mgrid[:100, :100].astype(float)
    mask = (x - 50) ** 2 + (y - 50) ** 2 < 40 ** 2
    dome = np.where(mask, np.sqrt(np.clip(1 - ((x - 50) ** 2 + (y - 50) ** 2) / 40 ** 2, 0, 1)), 0.0)
    spiked = dome.copy()
    spiked[30, 60] = 40.0
    plain, with_spike = robust_level(dome, mask), robust_level(spiked, mask)
    elsewhere = np.ones(mask.shape, bool)
    elsewhere[30, 60] = False
    assert np.abs(plain - with_spike)[elsewhere].max() < 0.01
    assert with_spike.max() <= 1.0
    # The maximum as the scale (the old way) flattens the dome to a fortieth.
    assert (spiked / spiked.max())[50, 50] < 0.03


def test_the_outline_rises_no_steeper_than_the_draft_angle():
    wall = np.zeros((60, 80))
    wall[10:50, 15:65] = 5.0  # a 5 mm block: vertical walls
    y, x = np.mgrid[:60, :80]
    wall[10:50, 15:65] += 0.5 * np.sin(x[10:50, 15:65] / 3.0)  # detail on top
    mask = wall > 0
    for angle, pixel_mm in ((30.0, 0.5), (60.0, 0.5), (60.0, 2.0)):
        edged = draft_edges(wall, mask, pixel_mm=pixel_mm, angle_deg=angle)
        slope = np.hypot(*np.gradient(edged, pixel_mm))
        ring = mask & (np.gradient(mask.astype(float))[0] != 0) | (np.gradient(mask.astype(float))[1] != 0)
        steepest = np.degrees(np.arctan(slope[ring].max()))
        assert steepest <= angle + 1.0, (angle, steepest)
        assert (edged <= wall).all() and (edged[~mask] == 0).all()
    # An 80 x 100 mm block is large for its 5.5 mm: inside, where the 60 degree cone stands
    # far above it, the relief is untouched.
    assert np.array_equal(edged[25:35, 35:45], wall[25:35, 35:45])


def test_a_figure_too_narrow_for_its_height_is_lowered_not_cut_to_a_tent():
    rows, cols = 420, 480
    y, x = np.mgrid[:rows, :cols].astype(float)
    # A small figure (6 x 14 mm at 0.2 mm a pixel) standing 4 mm with detail on its top, and
    # a large one (80 x 82 mm, 5 mm) beside it.
    small = ((x - 20) / 15) ** 2 + ((y - 35) / 35) ** 2 < 1
    height = np.where(small, 4.0 + 0.3 * np.sin(y / 2.0), 0.0)
    large = np.zeros((rows, cols), bool)
    large[10:410, 60:470] = True
    height[large] = 5.0 + 0.3 * np.sin(x[large] / 2.0)
    mask = height > 0
    pixel_mm = 0.2
    for option, under_cone in (("lowered", 0.75), ("cut", 0.0)):
        edged = draft_edges(height, mask, pixel_mm=pixel_mm, angle_deg=60.0, round_mm=0.01, under_cone=under_cone)
        ratio = edged[small] / height[small]
        if option == "lowered":
            # Three quarters of the figure keep its shape, scaled by one factor; the rest is
            # the rounded rim (a few where the rounding meets the cone).
            factor = np.median(ratio)
            assert 0.2 < factor < 0.8
            assert np.mean(np.abs(ratio - factor) < 1e-6) >= 0.7
            assert edged[small].max() < 0.8 * height[small].max()
            # The large figure beside it is not lowered: only its rim is cut.
            inner = large & (x > 80) & (x < 450) & (y > 30) & (y < 390)
            assert np.array_equal(edged[inner], height[inner])
        else:
            # Cut alone, nine tenths of it is the cone: a tent whose ridge is the medial axis.
            assert np.mean(ratio > 1 - 1e-6) < 0.15


def test_a_picture_the_draft_lowered_is_reported_with_the_fix(tmp_path):
    from relief.export import ExportOptions, draft_warnings, export_relief

    rows, cols = 300, 400
    y, x = np.mgrid[:rows, :cols].astype(float)
    # Three pedestrians 6 x 22 mm on a 150 mm plaque (0.375 mm a pixel), 5 mm asked.
    small = np.zeros((rows, cols))
    for centre in (100, 200, 300):
        small = np.maximum(small, 1 - ((x - centre) / 8) ** 2 - ((y - 150) / 30) ** 2)
    options = ExportOptions(formats=("exr",))
    report = export_relief(np.clip(small, 0, None), tmp_path, "small", options)
    (warning,) = draft_warnings(report, options)
    assert report.relief_top_mm < 0.9 * report.relief_depth_mm
    assert f"{report.relief_top_mm:.2f} mm" in warning and "--size-mm" in warning and "--edge-angle" in warning
    # Upright edges keep the depth asked; so does a figure large for its height.
    upright = ExportOptions(formats=("exr",), edge_angle_deg=0.0)
    assert draft_warnings(export_relief(np.clip(small, 0, None), tmp_path, "upright", upright), upright) == []
    large = np.clip(1 - ((x - 200) / 150) ** 2 - ((y - 150) / 120) ** 2, 0, None)
    assert draft_warnings(export_relief(large, tmp_path, "large", options), options) == []


def test_faces_get_a_larger_share_of_the_depth():
    height, mask = _bust()
    face = (38.0, 20.0, 62.0, 50.0)  # the head's face box
    emphasised = robust_level(emphasise_faces(height, mask, [face], emphasis=0.3), mask)
    plain = robust_level(height, mask)
    head, chest = np.s_[25:45, 40:60], np.s_[90:110, 30:70]
    assert np.median(emphasised[head]) > 1.15 * np.median(plain[head])
    assert np.median(emphasised[chest]) <= 1.01 * np.median(plain[chest])  # the rest about where it was
    assert np.array_equal(emphasise_faces(height, mask, [face], emphasis=0.0), height)


def test_a_sunk_head_is_lifted_to_its_own_persons_floor():
    # Two persons side by side: the left one near (10 high, its head 8), the right one
    # behind (4 high), its head sunk to 1.6 (a face the network read as a hollow).
    height, persons = np.zeros((120, 200)), np.zeros((120, 200), np.uint8)
    persons[10:120, 10:90], persons[10:120, 110:190] = 1, 2
    height[persons == 1], height[persons == 2] = 10.0, 4.0
    height[15:45, 35:65], height[15:45, 135:165] = 8.0, 1.6
    mask, faces = persons > 0, [(35.0, 15.0, 65.0, 45.0), (135.0, 15.0, 165.0, 45.0)]
    plain = emphasise_faces(height, mask, faces, emphasis=0.3)
    lifted = emphasise_faces(height, mask, faces, emphasis=0.3, head_share=0.6, persons=persons)
    near, far = np.s_[15:45, 35:65], np.s_[15:45, 135:165]
    assert np.array_equal(lifted[near], plain[near])  # a head standing out already keeps its emphasis
    assert np.median(plain[far]) < 0.55 * 4.0
    assert abs(np.median(lifted[far]) - 0.6 * 4.0) < 0.01  # lifted to 0.6 of its own person ...
    assert lifted[far].max() < 4.0 * (1 + 1.5)  # ... within the largest emphasis ...
    assert np.median(lifted[far]) < np.median(plain[near])  # ... and still behind the nearer person
    # Against the whole mask's height (no ids) the far head is lifted much further.
    assert np.median(emphasise_faces(height, mask, faces, emphasis=0.3, head_share=0.6)[far]) > 3.0
    assert np.array_equal(emphasise_faces(height, mask, faces, emphasis=0.3, head_share=0.0, persons=persons), plain)


@pytest.mark.parametrize("option, value, words", [
    ("--face-emphasis", "5", "--face-emphasis"),
    ("--head-share", "1", "--head-share"),
    ("--frame-fade", "0.9", "--frame-fade"),
    ("--frame-edges", "float", "--frame-edges"),
    ("--scale-percentile", "101", "--scale-percentile"),
    ("--edge-angle", "95", "--edge-angle"),
])
def test_every_composition_option_is_validated_before_work(tmp_path, option, value, words):
    out = tmp_path / "out"
    result = subprocess.run([PREDICT, str(ROOT / "examples" / "photos" / "grace_hopper.jpg"), "--out", str(out),
                             option, value], capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    assert words in result.stderr and not out.exists()


@pytest.mark.slow
def test_a_real_bust_cut_by_the_frame_sinks_into_the_base(tmp_path):
    from relief.io import read_exr

    photo = ROOT / "examples" / "photos" / "grace_hopper.jpg"
    shares = {}
    for mode in ("keep", "sink"):
        out = tmp_path / mode
        # The face's own depth and the heads' floor off: they would put the highest points on
        # the face either way.
        result = subprocess.run([PREDICT, str(photo), "--out", str(out), "--formats", "exr", "--frame-edges", mode,
                                 "--face-depth", "0", "--head-share", "0"],
                                capture_output=True, text=True)
        assert result.returncode == 0, result.stderr
        relief = read_exr(out / "grace_hopper.relief.exr")[0]["Y"]
        shares[mode] = _top_share_at_frame(relief, relief > 0), _height_at_frame(relief, relief > 0)
        report = json.loads((out / "grace_hopper.json").read_text())
        assert report["composition"]["frame_edges"] == mode and report["composition"]["cut_by_frame"]
    # As predicted, the bust stands high where the frame cuts it (its median there 0.77 of the
    # relief's 95th percentile with the v3.8 model, 0.85 with v3.7, 0.91 with v3.6), and with
    # the models up to v3.6 the frame took a share of the top itself (0.090 with v3.6, over 0.1
    # before; none with v3.7 or v3.8); sunk (0.02 with v3.8 as with v3.7), the frame takes none
    # of the top and the bust meets the base there.
    assert shares["keep"][1] > 0.5 and shares["sink"][1] < 0.1 and shares["sink"][0] < 0.05, shares


def _height_at_frame(height, mask, share=0.02):
    """The persons' median height within ``share`` of the long side of the frame, as a share
    of their 95th percentile."""
    band = np.zeros(mask.shape, bool)
    b = max(1, round(share * max(mask.shape)))
    band[:b] = band[-b:] = band[:, :b] = band[:, -b:] = True
    inside = height[mask & band]
    return float(np.median(inside) / np.percentile(height[mask], 95)) if inside.size else 0.0


def test_a_narrow_high_head_on_a_wide_body_lowers_the_figure_not_cuts_the_face(monkeypatch):
    import relief.core.compose as compose

    # 0.25 mm a pixel: a body 30 x 22 mm rising to 2 mm, a head 10 mm across on its top edge
    # rising to 5 mm, the relief's highest tenth on it.
    y, x = np.mgrid[:200, :200].astype(float)
    body = np.clip(1 - ((x - 100) / 60) ** 2 - ((y - 120) / 45) ** 2, 0, None)
    head = np.clip(1 - ((x - 100) / 20) ** 2 - ((y - 75) / 20) ** 2, 0, None)
    height = np.maximum(2.0 * np.sqrt(body), 5.0 * np.sqrt(head))
    mask = height > 0
    top = height >= np.percentile(height[mask], 90)
    assert (top & (head > 0)).sum() == top.sum()

    def face_kept(edged):
        ratio = edged[top] / height[top]
        return np.mean(np.abs(ratio - ratio.max()) < 1e-3)

    edged = draft_edges(height, mask, pixel_mm=0.25, angle_deg=60.0, round_mm=0.01)
    monkeypatch.setattr(compose, "DRAFT_TOP_UNDER_CONE", 0.0)  # the face rule off
    cut = draft_edges(height, mask, pixel_mm=0.25, angle_deg=60.0, round_mm=0.01)
    # Cut alone, almost half of the face is the cone's planes (the body below it untouched:
    # the figure is not lowered); lowered first, nearly all of the face keeps its shape.
    assert face_kept(cut) < 0.7 and cut.max() > 4.9
    assert face_kept(edged) >= 0.93 and edged.max() < 0.9 * height.max()
    # The body goes down with it, by the same factor.
    inner = (body > 0.6) & (y > 120)
    ratio = edged[inner] / height[inner]
    assert np.ptp(ratio) < 1e-6 and ratio[0] < 0.9

"""Persons far smaller than the training persons get a structure pass of their own
(relief.person_crops), pasted back in the gradient domain (relief.core.paste)."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from relief.core import gradient
from relief.core.paste import paste_person
from relief.person_crops import MAX_CROP_ZOOM, plan_crops

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "tests" / "data" / "shipped-model"
INFO = {"trained_resolution": 256, "person_height_fraction": {"p10": 0.5, "p50": 0.75, "p90": 0.9}}


def _two_persons():
    labels = np.zeros((40, 60), np.uint8)
    labels[5:35, 5:25] = 1
    labels[8:30, 25:45] = 2  # touching person 1 along column 25
    height = np.where(labels == 1, 4.0, np.where(labels == 2, 2.0, 0.0))
    return labels, height


def test_the_pasted_person_takes_the_pieces_shape_and_nothing_else_moves():
    labels, height = _two_persons()
    yy, xx = np.mgrid[:40, :60].astype(np.float64)
    bump = np.where(labels == 1, 4.0 + 3.0 * np.exp(-((yy - 20) ** 2 + (xx - 15) ** 2) / 30.0), 0.0)
    box = (2, 2, 28, 38)
    out = paste_person(height, bump[2:38, 2:28] + 100.0, labels, 1, box)  # any offset: only differences count
    assert np.array_equal(out[labels != 1], height[labels != 1])
    inside = (labels == 1) & np.roll(labels == 1, 1, 1) & np.roll(labels == 1, -1, 1)
    gx, _ = gradient(out)
    bx, _ = gradient(bump)
    assert np.abs(gx - bx)[inside].max() < 0.05 * np.abs(bx).max()
    # Where it meets person 2 it keeps the whole relief's step (4 against 2), not the piece's.
    assert out[20, 24] - out[20, 25] == pytest.approx(2.0, abs=0.3)


def test_a_person_not_in_the_box_or_not_there_leaves_the_relief_alone():
    labels, height = _two_persons()
    assert np.array_equal(paste_person(height, np.zeros((10, 10)), labels, 3, (0, 0, 10, 10)), height)
    with pytest.raises(ValueError, match="box"):
        paste_person(height, np.zeros((5, 5)), labels, 1, (0, 0, 10, 10))


def test_only_persons_far_below_the_training_size_get_a_crop_and_it_holds_them(monkeypatch):
    labels = np.zeros((768, 2048), np.uint8)
    labels[100:700, 100:400] = 1  # 600 px tall: 225 px in a 0.375 pass, the training size
    labels[500:580, 1500:1530] = 2  # 80 px tall: 30 px in that pass
    crops = plan_crops(labels, 0.375, INFO)
    assert [crop.label for crop in crops] == [2]
    (crop,) = crops
    x0, y0, x1, y1 = crop.box
    assert x0 <= 1500 and y0 <= 500 and x1 >= 1530 and y1 >= 580
    assert crop.zoom == pytest.approx(MAX_CROP_ZOOM, rel=0.02)  # 80 px wants 288: as far as allowed
    assert crop.size[0] / crop.size[1] == pytest.approx((x1 - x0) / (y1 - y0), rel=0.02)
    # A person at the frame's corner: the box stays inside the photo.
    labels[:] = 0
    labels[0:60, 2010:2048] = 3
    (corner,) = plan_crops(labels, 0.375, INFO)
    assert corner.box[0] >= 0 and corner.box[1] == 0 and corner.box[2] == 2048
    # A photo SNet already sees at its own size, with crops that may not enlarge it: none.
    assert plan_crops(labels, 1.0, INFO)
    monkeypatch.setattr("relief.person_crops.MAX_CROP_ZOOM", 1.0)
    assert plan_crops(labels, 1.0, INFO) == []


def test_the_photo_job_gives_a_small_person_its_own_pass_and_leaves_the_rest():
    from relief.predict import load_networks, predict_relief

    networks = load_networks()
    rgb = np.asarray(Image.open(SHIPPED / "three-persons.png").convert("RGB"), np.float32) / 255
    mask = np.asarray(Image.open(SHIPPED / "three-persons.mask.png")) > 127
    # The photo's persons at a third of their size, bottom right of a wide frame.
    small = np.asarray(Image.fromarray((rgb * 255).astype(np.uint8)).resize((133, 100), Image.LANCZOS)) / 255.0
    small_mask = np.asarray(Image.fromarray(mask).resize((133, 100), Image.NEAREST))
    photo = np.full((400, 1200, 3), 0.5, np.float32)
    ids = np.zeros((400, 1200), np.uint8)
    photo[:300, :400] = rgb
    ids[:300, :400] = mask
    photo[290:390, 1000:1133] = small
    ids[290:390, 1000:1133] = np.where(small_mask, 2, 0)
    one = predict_relief(photo, ids > 0, networks=networks)
    own = predict_relief(photo, ids > 0, networks=networks, instances=ids)
    cropped = [crop["person"] for crop in own.person_crops]
    assert one.person_crops == [] and cropped[0] == 2  # the smallest first (the wide frame shrinks the others too)
    assert np.array_equal(own.height[~np.isin(ids, cropped)], one.height[~np.isin(ids, cropped)])
    assert np.abs(own.height - one.height)[ids == 2].mean() > 0.01 * one.height[ids == 2].mean()
    assert (own.height[ids == 2] >= 0).all() and own.height[ids == 2].max() > 0

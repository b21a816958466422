"""relief-soup: the weight average of SNet model files, written and read as a model file."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

INFO = {"stage": "snet-l2", "style": "l2", "loss": "l2", "loss_params": {"alpha": 4.0}, "trained_resolution": 256}


def _model(tmp_path, name, seed, variant="tiny-canvas", **info):
    import torch

    from relief.model import save_model
    from relief.networks import build_network

    torch.manual_seed(seed)
    network = build_network(variant)
    # Batch-norm statistics away from their start, so that averaging them is seen.
    for module in network.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-1, 1)
            module.running_var.uniform_(0.5, 2)
    return save_model(tmp_path / name, network.eval(), variant, {**INFO, **info})[0]


def test_the_soup_is_the_mean_of_its_ingredients_weights_and_predicts_as_a_model(tmp_path):
    import torch
    from safetensors.torch import load_file

    from relief.model import load_model
    from relief.predict import run_network
    from train.soup import main

    a, b, c = (_model(tmp_path, name, seed) for name, seed in (("a", 1), ("b", 2), ("c", 3)))
    result = CliRunner().invoke(main, [str(a), str(b), str(c), "--out", str(tmp_path / "soup.safetensors")])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["ingredients"] == 3 and report["style"] == "l2"
    weights = [load_file(str(path)) for path in (a, b, c)]
    soup = load_file(str(tmp_path / "soup.safetensors"))
    for key, value in soup.items():
        if value.is_floating_point():
            assert torch.allclose(value, sum(w[key] for w in weights) / 3, atol=1e-6), key
    assert any(not torch.equal(soup[key], weights[0][key]) for key in soup if "running_mean" in key)
    network, info = load_model(tmp_path / "soup.safetensors")  # the checksum is the weights'
    assert info["stage"] == "soup" and [i["model"] for i in info["soup_of"]] == [str(a), str(b), str(c)]
    assert info["trained_resolution"] == 256 and info["loss_params"] == {"alpha": 4.0} and "loss" not in info
    assert [i["loss"] for i in info["soup_of"]] == ["l2"] * 3
    rgb = np.random.default_rng(0).random((32, 32, 3))
    mask = np.zeros((32, 32), bool)
    mask[4:28, 8:24] = True
    assert np.isfinite(run_network(network, rgb, mask)).all()


def test_a_soup_of_one_network_twice_predicts_as_that_network(tmp_path):
    from relief.model import load_model
    from relief.predict import run_network
    from train.soup import make_soup

    a = _model(tmp_path, "a", 1)
    make_soup([a, a], tmp_path / "soup", style="normal")
    rgb = np.random.default_rng(1).random((32, 32, 3))
    mask = np.zeros((32, 32), bool)
    mask[2:30, 6:26] = True
    (original, _), (soup, info) = load_model(a), load_model(tmp_path / "soup")
    assert info["style"] == "normal"
    assert np.array_equal(run_network(original, rgb, mask), run_network(soup, rgb, mask))


@pytest.mark.parametrize("other, words", [
    (dict(variant="tiny-dome"), "network differs"),
    (dict(loss_params={"alpha": 2.0}), "loss_params differs"),
    (dict(trained_resolution=512), "trained_resolution differs"),
])
def test_ingredients_that_do_not_fit_are_refused_naming_the_file(tmp_path, other, words):
    from relief.model import ModelError
    from train.soup import make_soup

    a = _model(tmp_path, "a", 1)
    variant = other.pop("variant", "tiny-canvas")
    b = _model(tmp_path, "b", 2, variant=variant, **other)
    with pytest.raises(ModelError, match=f"{b}: its {words.split()[0]}"):
        make_soup([a, b], tmp_path / "soup")
    assert not (tmp_path / "soup.safetensors").exists()


def test_a_soup_of_one_file_or_of_a_detail_network_is_refused(tmp_path):
    from relief.model import ModelError
    from train.soup import make_soup

    a = _model(tmp_path, "a", 1)
    with pytest.raises(ModelError, match="two model files or more"):
        make_soup([a], tmp_path / "soup")
    d = _model(tmp_path, "d", 1, variant="tiny", stage="dnet")
    with pytest.raises(ModelError, match="a DNet"):
        make_soup([d, d], tmp_path / "soup")

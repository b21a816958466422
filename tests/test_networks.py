"""Every network variant runs forward and backward at odd sizes, keeps the shape, makes no NaN."""

import pytest
import torch

from relief.core import fuse_scales
from relief.networks import VARIANTS, build_network, network_input


@pytest.mark.parametrize("variant", sorted(VARIANTS))
@pytest.mark.parametrize("size", [(100, 77), (33, 64)])
def test_forward_backward_keeps_shape(variant, size):
    torch.manual_seed(0)
    net = build_network(variant)
    photo = torch.rand(2, 3, *size)
    mask = (torch.rand(2, 1, *size) > 0.5).float()
    dome = torch.rand(2, 1, *size) * 5 if net.prior else None
    canvas = torch.rand(2, 4, *size) * 40 if net.canvas else None
    out = net(network_input(photo, mask, dome, canvas))
    assert out.shape == (2, 1, *size)
    assert torch.isfinite(out).all()
    out.square().mean().backward()
    grads = [p.grad for p in net.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


def test_variants_are_data():
    custom = dict(VARIANTS["tiny"], growth=6)
    assert build_network(custom)(torch.rand(1, 4, 20, 24)).shape == (1, 1, 20, 24)
    with pytest.raises(ValueError, match="unknown network variant"):
        build_network("resnet")
    with pytest.raises(ValueError, match="expected input"):
        build_network("tiny")(torch.rand(1, 3, 16, 16))


def test_a_prior_network_starts_at_the_scaled_dome_and_learns_a_correction():
    import numpy as np

    from relief.core import dome_height
    from relief.networks import DOME_SCALE, needs_dome

    torch.manual_seed(0)
    net = build_network("tiny-dome")
    assert needs_dome(net) and not needs_dome(build_network("tiny"))
    mask = np.zeros((40, 30), bool)
    mask[5:35, 8:22] = True
    dome = torch.from_numpy(dome_height(mask).astype(np.float32))[None, None]
    m = torch.from_numpy(mask.astype(np.float32))[None, None]
    x = network_input(torch.rand(1, 3, 40, 30), m, dome)
    out = net(x)
    torch.testing.assert_close(out, DOME_SCALE * dome)  # untrained: exactly the dome baseline
    with pytest.raises(ValueError, match=r"expected input \(B, 5"):
        net(x[:, :4])
    target = 3.0 * dome + torch.linspace(0, 2, 30)  # something the dome alone is not
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-2)
    first = None
    for _ in range(60):
        loss = (net(x) - target).square().mean()
        first = first if first is not None else loss.item()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert loss.item() < 0.2 * first


def test_fusion_keeps_structure_and_adds_detail_in_the_laplacian():
    import numpy as np

    from relief.core import divergence, gradient

    rng = np.random.default_rng(0)
    structure = rng.normal(size=(16, 20)).cumsum(axis=1)
    fused = fuse_scales(structure, np.zeros((64, 80)))
    from relief.core.fusion import upsample_height

    base = upsample_height(structure, (64, 80))
    np.testing.assert_allclose(fused, base, atol=1e-8)
    assert np.ptp(base) == pytest.approx(4 * np.ptp(structure), rel=0.1)  # heights rescale with size
    detail = rng.normal(size=(64, 80))
    mask = np.zeros((64, 80), bool)
    mask[10:50, 20:60] = True
    added = fuse_scales(structure, detail, mask=mask) - base
    # The detail layer's Laplacian is DNet's output (less its mean) where it carries only
    # high frequencies, and it leaves the structure's low frequencies alone.
    from scipy.ndimage import gaussian_filter

    plain = fuse_scales(np.zeros((64, 80)), detail, mask=mask)  # equal sizes: no high-pass
    assert np.abs(gaussian_filter(added, 8)).max() < 0.25 * np.abs(gaussian_filter(plain, 8)).max()
    inside = np.where(mask, detail - detail[mask].mean(), 0.0)
    np.testing.assert_allclose(divergence(*gradient(plain)), inside - inside.mean(), atol=1e-8)
    assert fuse_scales(structure, detail, mask=mask, detail_weight=0.0) == pytest.approx(base)


def test_an_untrained_canvas_network_gives_the_dome_exactly_whatever_the_canvases():
    from relief.networks import build_network

    torch.manual_seed(0)
    network = build_network("tiny-canvas").eval()
    inputs = torch.rand(2, 5, 36, 44)
    for canvas in (torch.zeros(2, 4, 36, 44), torch.rand(2, 4, 36, 44) * 80):
        out = network(torch.cat([inputs, canvas], dim=1))
        assert torch.equal(out, network.prior_scale * inputs[:, 4:5])


def test_a_dome_network_widened_to_canvases_keeps_its_output_and_can_learn_from_them():
    from relief.networks import build_network, widen_to_canvas

    torch.manual_seed(1)
    dome = build_network("tiny-dome")
    for parameter in dome.parameters():  # a "trained" network: every weight in use
        torch.nn.init.normal_(parameter, std=0.1)
    dome.eval()
    widened = widen_to_canvas(dome.state_dict(), "tiny-canvas").eval()
    inputs, canvas = torch.rand(2, 5, 36, 44), torch.rand(2, 4, 36, 44) * 80
    assert torch.equal(dome(inputs), widened(torch.cat([inputs, canvas], dim=1)))
    # The canvases' weights get gradients: a training step makes the output depend on them.
    widened.train()
    optimiser = torch.optim.SGD(widened.parameters(), lr=0.05)
    loss = (widened(torch.cat([inputs, canvas], dim=1)) - canvas[:, 2:3] / 64).pow(2).mean()
    loss.backward()
    assert widened.stem[0].weight.grad[:, 5:].abs().sum() > 0
    optimiser.step()
    widened.eval()
    with torch.no_grad():
        a = widened(torch.cat([inputs, canvas], dim=1))
        b = widened(torch.cat([inputs, torch.zeros_like(canvas)], dim=1))
    assert (a - b).abs().max() > 0


def test_a_face_only_canvas_network_learns_from_the_face_canvas_and_never_sees_the_body():
    from relief.networks import build_network

    torch.manual_seed(0)
    network = build_network("tiny-canvas-face")
    inputs, canvas = torch.rand(2, 5, 36, 44), torch.rand(2, 4, 36, 44) * 80
    optimiser = torch.optim.SGD(network.parameters(), lr=1e-3)
    for _ in range(3):
        loss = (network(torch.cat([inputs, canvas], dim=1)) - canvas[:, 0:1] / 64).pow(2).mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    assert network.stem[0].weight[:, 7:].abs().sum() == 0  # the body pair's weights never moved
    network.eval()
    with torch.no_grad():
        seen = network(torch.cat([inputs, canvas], dim=1))
        no_body = canvas.clone()
        no_body[:, 2:] = 0
        no_face = canvas.clone()
        no_face[:, :2] = 0
        assert torch.equal(seen, network(torch.cat([inputs, no_body], dim=1)))
        assert (seen - network(torch.cat([inputs, no_face], dim=1))).abs().max() > 0


def test_a_canvas_network_needs_the_dome():
    from relief.networks import build_network

    with pytest.raises(ValueError, match="corrects the dome"):
        build_network(dict(VARIANTS["tiny"], canvas=True))


def test_prediction_gives_a_canvas_network_its_canvases_at_the_structure_size():
    import numpy as np

    from relief.predict import canvas_at, run_network

    torch.manual_seed(2)
    network = build_network("tiny-canvas").eval()
    rgb, mask = np.random.default_rng(0).random((30, 40, 3)), np.zeros((30, 40), bool)
    mask[5:25, 10:30] = True
    # Untrained: the dome, with empty canvases as with real ones.
    canvas = np.zeros((4, 30, 40), np.float32)
    canvas[2][mask], canvas[3][mask] = 12.0, 1.0
    assert np.array_equal(run_network(network, rgb, mask), run_network(network, rgb, mask, canvas=canvas))
    # Halved, a depth in pixels halves and the coverage stays a coverage.
    small = canvas_at(canvas, (20, 15))
    assert small.shape == (4, 15, 20) and np.isclose(small[2].max(), 6.0) and set(np.unique(small[3])) == {0.0, 1.0}
    with pytest.raises(ValueError, match="4 channels"):
        canvas_at(canvas[:3], (20, 15))


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_prediction_forward_gives_the_training_forward_values(variant):
    """Without gradients an eval-mode network runs without concatenations (dense blocks into
    one buffer, convolutions of concatenations split by input channel): the same output."""
    torch.manual_seed(1)
    net = build_network(variant)
    for module in net.modules():  # running statistics and affine terms other than 0 and 1
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            torch.nn.init.uniform_(module.weight, 0.5, 1.5)
            torch.nn.init.uniform_(module.bias, -0.2, 0.2)
    torch.nn.init.normal_(net.head.weight, std=0.1)  # the prior variants' head starts at zero
    net.eval()
    size = (37, 50)
    photo, mask = torch.rand(1, 3, *size), (torch.rand(1, 1, *size) > 0.4).float()
    dome = torch.rand(1, 1, *size) * 5 if net.prior else None
    canvas = torch.rand(1, 4, *size) * 40 if net.canvas else None
    x = network_input(photo, mask, dome, canvas)
    for memory_format in (torch.contiguous_format, torch.channels_last):
        net.to(memory_format=memory_format)
        x = x.contiguous(memory_format=memory_format)
        with torch.enable_grad():
            trained = net(x)  # the layers' plain forward, as in training
        with torch.inference_mode():
            predicted = net(x)
        assert trained.requires_grad and not predicted.requires_grad
        trained = trained.detach()
        if net.prior:  # the networks' own part, without the dome both add
            trained, predicted = (out - net.prior_scale.detach() * dome for out in (trained, predicted))
        torch.testing.assert_close(predicted, trained, rtol=1e-5, atol=1e-5 * float(trained.abs().max()))


def test_the_mirrored_pass_is_the_mean_of_the_photo_and_its_mirror_and_symmetric():
    """run_network(mirror=True): the mean of the network on the input and, mirrored back, on
    the mirrored input; so a mirrored photo gets the mirrored relief, which one pass of a
    trained network (its weights not symmetric) does not give."""
    import numpy as np

    from relief.predict import run_network

    torch.manual_seed(3)
    network = build_network("tiny-canvas").eval()
    for module in network.modules():  # weights off the dome fallback's zeros, as trained ones are
        if isinstance(module, torch.nn.Conv2d):
            torch.nn.init.normal_(module.weight, std=0.2)
    rng = np.random.default_rng(4)
    rgb, mask = rng.random((24, 36, 3)), np.zeros((24, 36), bool)
    mask[3:21, 5:24] = True
    canvas = rng.random((4, 24, 36)).astype(np.float32)
    once = run_network(network, rgb, mask, canvas=canvas)
    mirrored_once = run_network(network, rgb[:, ::-1], mask[:, ::-1], canvas=canvas[:, :, ::-1])
    both = run_network(network, rgb, mask, canvas=canvas, mirror=True)
    assert np.allclose(both, 0.5 * (once + mirrored_once[:, ::-1]), atol=1e-5)
    assert not np.allclose(once, mirrored_once[:, ::-1], atol=1e-3)
    mirrored_both = run_network(network, rgb[:, ::-1], mask[:, ::-1], canvas=canvas[:, :, ::-1], mirror=True)
    assert np.allclose(mirrored_both[:, ::-1], both, atol=1e-5)

"""Models: shapes, parameter counts against closed forms, SegNet's index unpooling, FCN's bilinear
deconvolution, the registry's errors and checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from floorline.errors import InputError
from floorline.segmentation import MODEL_NAMES
from floorline.segmentation.errors import ModelFileError, SegmentationInputError, UnknownModelError
from floorline.segmentation.models import (
    create_model,
    load_checkpoint,
    load_model,
    save_checkpoint,
)
from floorline.segmentation.models.base import scaled
from floorline.segmentation.models.fcn32s import bilinear_kernel

VGG = ((64, 64), (128, 128), (256, 256, 256), (512, 512, 512), (512, 512, 512))
SMALL = {"segnet": 0.0625, "unet": 0.0625, "fcn32s": 0.03125, "fast": 0.5}


def conv(cin, cout, k, bias):
    return k * k * cin * cout + (cout if bias else 0)


def segnet_params(width):
    """Closed form: 13 encoder convs + BN, mirrored decoder, last conv to 2 classes with bias."""
    enc = [[scaled(c, width) for c in b] for b in VGG]
    total, cin = 0, 3
    for block in enc:
        for c in block:
            total += conv(cin, c, 3, False) + 2 * c
            cin = c
    for i, block in enumerate(reversed(enc)):
        c = block[-1]
        total += (len(block) - 1) * (conv(c, c, 3, False) + 2 * c)
        if i < 4:
            below = enc[3 - i][-1]
            total += conv(c, below, 3, False) + 2 * below
        else:
            total += conv(c, 2, 3, True)
    return total


def unet_params(width):
    ch = [scaled(c, width) for c in (64, 128, 256, 512, 1024)]

    def double(a, b):
        return conv(a, b, 3, False) + 2 * b + conv(b, b, 3, False) + 2 * b

    total, cin = 0, 3
    for c in ch:
        total += double(cin, c)
        cin = c
    for c in reversed(ch[:-1]):
        total += conv(cin, c, 2, True) + double(2 * c, c)
        cin = c
    return total + conv(cin, 2, 1, True)


def test_segnet_full_width_is_the_papers_size():
    model = create_model("segnet", width=1.0)
    n = model.num_parameters()
    assert n == segnet_params(1.0)
    assert 29.2e6 < n < 29.8e6  # the paper's ~29.5 M
    assert sum(isinstance(m, torch.nn.Conv2d) for m in model.encoder.modules()) == 13
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in model.encoder.modules()) == 13


@pytest.mark.parametrize("width", [0.25, 0.5])
def test_segnet_width_multiplier(width):
    assert create_model("segnet", width=width).num_parameters() == segnet_params(width)


@pytest.mark.parametrize("width", [0.125, 1.0])
def test_unet_parameter_count(width):
    assert create_model("unet", width=width).num_parameters() == unet_params(width)


def test_fcn32s_parameter_count_small():
    w = 0.125
    chans = [scaled(c, w) for blk in VGG for c in blk]
    vgg = sum(conv(a, b, 3, False) + 2 * b for a, b in zip([3, *chans[:-1]], chans))
    fc = scaled(4096, w)
    head = conv(scaled(512, w), fc, 7, True) + conv(fc, fc, 1, True) + conv(fc, 2, 1, True) + 2 * 2 * 64 * 64
    assert create_model("fcn32s", width=w).num_parameters() == vgg + head


def test_fast_model_is_small():
    n = create_model("fast").num_parameters()
    assert 0.1e6 <= n <= 1.2e6


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_forward_shapes_any_input_size(name):
    torch.manual_seed(0)
    model = create_model(name, width=SMALL[name], input_size=(64, 64)).eval()
    with torch.no_grad():
        out = model(torch.rand(2, 3, 50, 70))
        same = model(torch.rand(1, 3, 64, 64))
    assert out.shape == (2, 2, 50, 70)
    assert same.shape == (1, 2, 64, 64)
    assert torch.isfinite(out).all()
    expected = {"name": name, "width": SMALL[name], "input_size": [64, 64]}
    if name == "fast":
        expected["head"] = "column"
    assert model.config == expected


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_config_rebuilds_the_architecture(name):
    model = create_model(name, width=SMALL[name], input_size=(96, 64))
    again = create_model(**model.config)
    assert {k: v.shape for k, v in model.state_dict().items()} == {
        k: v.shape for k, v in again.state_dict().items()
    }


def test_resize_inside_the_model_is_area_for_integer_factors():
    model = create_model("fast", width=0.5, input_size=(32, 24)).eval()
    seen = {}
    model.stem.register_forward_pre_hook(lambda _m, args: seen.setdefault("x", args[0]))
    x = torch.rand(1, 3, 48, 64)
    with torch.no_grad():
        model(x)
    expected = (x.reshape(1, 3, 24, 2, 32, 2).mean(dim=(3, 5)) - model.mean) / model.std
    torch.testing.assert_close(seen["x"], expected)


# --- SegNet's pooling indices ---------------------------------------------------------------------


def tiny_segnet():
    """Training mode: batch statistics keep a freshly initialised deep net's activations alive
    (with the initial running statistics, eval mode decays them to a constant output)."""
    torch.manual_seed(1)
    return create_model("segnet", width=0.0625, input_size=(64, 64)).train()


def test_unpooled_values_sit_exactly_at_the_argmax_positions():
    model = tiny_segnet()
    captured = {}
    model.encoder[4].register_forward_hook(lambda _m, _a, out: captured.setdefault("pre_pool", out))
    model.decoder[0].register_forward_pre_hook(lambda _m, args: captured.setdefault("unpooled", args[0]))
    with torch.no_grad():
        model(torch.rand(2, 3, 64, 64))
    pre = captured["pre_pool"].numpy()
    b, c, h, w = pre.shape
    # independent: the winner of each 2×2 window by numpy, its value placed there, zeros elsewhere
    win = pre.reshape(b, c, h // 2, 2, w // 2, 2).transpose(0, 1, 2, 4, 3, 5).reshape(b, c, h // 2, w // 2, 4)
    arg = win.argmax(axis=-1)
    onehot = np.zeros_like(win)
    np.put_along_axis(onehot, arg[..., None], np.take_along_axis(win, arg[..., None], -1), axis=-1)
    expected = onehot.reshape(b, c, h // 2, w // 2, 2, 2).transpose(0, 1, 2, 4, 3, 5).reshape(b, c, h, w)
    np.testing.assert_array_equal(captured["unpooled"].numpy(), expected)
    assert (expected != 0).sum() > 0


def test_decoder_output_depends_on_the_indices():
    model = tiny_segnet()
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        feats, indices = model.encode(x)
        ref = model.decode(feats, indices)
        torch.testing.assert_close(ref, model.forward_logits(x))
        assert ref.std() > 1e-3
        # move every index of the shallowest pooling to another cell of its 2×2 window
        idx = indices[0]
        width = 64
        row, col = idx // width, idx % width
        moved = (row ^ 1) * width + (col ^ 1)
        shuffled = model.decode(feats, [moved, *indices[1:]])
    assert not torch.equal(moved, idx)
    assert (ref - shuffled).abs().max() > 1e-4


# --- FCN-32s --------------------------------------------------------------------------------------


def test_fcn_upsampling_starts_as_bilinear_interpolation():
    model = create_model("fcn32s", width=0.03125, input_size=(128, 96))
    coarse = torch.rand(1, 2, 3, 4)
    with torch.no_grad():
        up = model.upscore(coarse)
    ref = F.interpolate(coarse, scale_factor=32, mode="bilinear", align_corners=False)
    assert up.shape == ref.shape == (1, 2, 96, 128)
    # equal away from the border, where the deconvolution sees zeros and interpolation clamps
    torch.testing.assert_close(up[..., 16:-16, 16:-16], ref[..., 16:-16, 16:-16], atol=1e-5, rtol=1e-5)
    k = bilinear_kernel(2, 64)
    assert torch.equal(k[0, 1], torch.zeros(64, 64)) and k[0, 0].max() <= 1.0


# --- registry errors ------------------------------------------------------------------------------


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(UnknownModelError) as info:
        create_model("segnett")
    assert isinstance(info.value, InputError)
    for name in MODEL_NAMES:
        assert name in str(info.value)


@pytest.mark.parametrize(
    ("kw", "needle"),
    [
        ({"width": 0}, "width"),
        ({"width": "wide"}, "width"),
        ({"input_size": (100, 64)}, "multiples of 32"),
        ({"input_size": 64}, "input_size"),
        ({"depth": 3}, "depth"),
    ],
)
def test_bad_options_are_input_errors(kw, needle):
    with pytest.raises(SegmentationInputError, match=needle):
        create_model("segnet", **kw)


# --- checkpoints ----------------------------------------------------------------------------------


def test_checkpoint_round_trip_and_run_folder(tmp_path):
    torch.manual_seed(2)
    model = create_model("fast", width=0.5, input_size=(64, 48)).eval()
    x = torch.rand(1, 3, 48, 64)
    with torch.no_grad():
        ref = model(x)
    save_checkpoint(tmp_path / "run" / "best.pt", model, extra={"epoch": 3})
    for spec in (tmp_path / "run" / "best.pt", tmp_path / "run"):
        loaded, ckpt = load_checkpoint(spec)
        assert ckpt["extra"] == {"epoch": 3} and not loaded.training
        with torch.no_grad():
            torch.testing.assert_close(loaded(x), ref)


def test_bad_model_files_give_clear_errors(tmp_path):
    with pytest.raises(ModelFileError, match="no such"):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "empty_run").mkdir()
    with pytest.raises(ModelFileError, match=r"best\.pt"):
        load_model(tmp_path / "empty_run")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x00not a checkpoint" * 10)
    with pytest.raises(ModelFileError, match="not a readable checkpoint"):
        load_model(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(ModelFileError, match="not a floorline"):
        load_model(foreign)

    model = create_model("fast", width=0.5, input_size=(64, 48))
    path = save_checkpoint(tmp_path / "m.pt", model)
    ckpt = torch.load(path, weights_only=True)
    bad_name = dict(ckpt, config=dict(ckpt["config"], name="resnet"))
    torch.save(bad_name, tmp_path / "bad_name.pt")
    with pytest.raises(ModelFileError, match="valid names: segnet") as info:
        load_model(tmp_path / "bad_name.pt")
    assert "bad_name.pt" in str(info.value)
    wrong_width = dict(ckpt, config=dict(ckpt["config"], width=1.0))
    torch.save(wrong_width, tmp_path / "wrong_width.pt")
    with pytest.raises(ModelFileError, match="weights do not fit fast"):
        load_model(tmp_path / "wrong_width.pt")


def test_fcn32s_crops_sizes_that_are_not_multiples_of_32():
    model = create_model("fcn32s", width=0.03125, input_size=(100, 70)).eval()
    with torch.no_grad():
        assert model(torch.rand(1, 3, 70, 100)).shape == (1, 2, 70, 100)


def test_fast_column_head_masks_are_column_wise_free_space() -> None:
    torch.manual_seed(0)
    model = create_model("fast", width=0.5, input_size=(96, 72)).eval()
    assert model.config["head"] == "column"
    with torch.no_grad():
        logits = model(torch.rand(2, 3, 72, 96))
    mask = logits.argmax(1).numpy()
    # one drivable run at the bottom of every column: going down a column never leaves the floor
    assert (np.diff(mask.astype(int), axis=1) >= 0).all()
    # at the head's own resolution the two logits are log(1 - p) and log(p): softmax gives p itself
    with torch.no_grad():
        raw = model.forward_logits(torch.rand(1, 3, 72, 96))
    torch.testing.assert_close(torch.softmax(raw, dim=1)[:, 1], raw[:, 1].exp(), rtol=1e-4, atol=1e-5)


def test_column_logits_follow_the_boundary_distribution() -> None:
    from floorline.segmentation.models.fast import column_logits

    h, w = 5, 3
    scores = torch.full((1, 1, h, w), -30.0)
    top = torch.full((1, 1, 1, w), -30.0)
    scores[0, 0, 2, 0] = 30.0  # column 0: boundary at row 2
    top[0, 0, 0, 1] = 30.0  # column 1: no boundary in view
    scores[0, 0, 4, 2] = 30.0  # column 2: boundary at the bottom row
    mask = column_logits(scores, top).argmax(1)[0].numpy()
    np.testing.assert_array_equal(mask[:, 0], [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(mask[:, 1], [1, 1, 1, 1, 1])
    np.testing.assert_array_equal(mask[:, 2], [0, 0, 0, 0, 0])


def test_head_option_only_for_fast_and_old_configs_load_as_pixel() -> None:
    from floorline.segmentation.errors import SegmentationInputError
    from floorline.segmentation.models import model_from_config

    with pytest.raises(SegmentationInputError, match="head"):
        create_model("unet", width=0.25, head="column")
    with pytest.raises(SegmentationInputError, match="valid: column, pixel"):
        create_model("fast", head="stixel")
    old = model_from_config({"name": "fast", "width": 0.5, "input_size": [96, 72]})
    assert old.config["head"] == "pixel"

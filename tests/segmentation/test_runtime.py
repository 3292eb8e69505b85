"""The deployed segmenter: every MODEL spec, torch and onnxruntime agreeing, clear errors."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
import torch

from floorline.errors import InputError
from floorline.segmentation import runtime
from floorline.segmentation.errors import ModelFileError, SegmentationInputError
from floorline.segmentation.export import export_onnx
from floorline.segmentation.models import create_model, save_checkpoint
from floorline.segmentation.runtime import OnnxSegmenter, TorchSegmenter, load_segmenter

FRAME = (64, 48)  # (width, height) of the test frames


@pytest.fixture(scope="module")
def trained_like(tmp_path_factory):
    """A small fast model with non-trivial BatchNorm statistics, saved as a run folder and as ONNX."""
    torch.manual_seed(7)
    model = create_model("fast", width=0.5, input_size=(32, 24), head="pixel")  # a bias to centre
    model.train()
    with torch.no_grad():
        for _ in range(3):
            model(torch.rand(4, 3, 24, 32))
    model.eval()
    with torch.no_grad():  # centre the class margin so both classes occur in the masks
        margin = model(torch.rand(4, 3, 24, 32)).diff(dim=1).median()
        model.classifier.bias[1] -= margin
    root = tmp_path_factory.mktemp("runtime")
    save_checkpoint(root / "run" / "best.pt", model)
    export_onnx(model, root / "model.onnx", input_size=FRAME)
    return model, root


def frames(n, size=FRAME, seed=0):
    w, h = size
    return np.random.default_rng(seed).integers(0, 256, size=(n, h, w, 3), dtype=np.uint8)


def test_torch_and_onnx_give_the_same_masks(trained_like):
    model, root = trained_like
    torch_seg = load_segmenter(root / "run", backend="torch", threads=1)
    onnx_seg = load_segmenter(root / "model.onnx", backend="onnx", threads=1)
    assert isinstance(torch_seg, TorchSegmenter) and isinstance(onnx_seg, OnnxSegmenter)
    assert torch_seg.parameters == onnx_seg.parameters == model.num_parameters()
    batch = frames(3)
    x = torch.from_numpy(batch).permute(0, 3, 1, 2).float() / 255.0
    with torch.no_grad():
        logits = model(x).numpy()
    expected = logits.argmax(axis=1).astype(np.uint8)
    decided = np.abs(logits[:, 1] - logits[:, 0]) > 1e-4
    assert 0 < expected.mean() < 1  # both classes occur, so agreement means something
    for seg in (torch_seg, onnx_seg):
        masks = seg.predict_batch(batch)
        assert masks.shape == (3, 48, 64) and masks.dtype == np.uint8
        np.testing.assert_array_equal(masks[decided], expected[decided])
        np.testing.assert_array_equal(seg.predict(batch[0]), masks[0])


def test_other_frame_sizes_come_back_at_their_size(trained_like):
    _, root = trained_like
    for backend, spec in (("torch", root / "run" / "best.pt"), ("onnx", root / "model.onnx")):
        seg = load_segmenter(spec, backend=backend, threads=1)
        for size in ((100, 70), (40, 30)):
            mask = seg.predict(frames(1, size)[0])
            assert mask.shape == (size[1], size[0]) and set(np.unique(mask)) <= {0, 1}
        mixed = seg.predict_batch([frames(1, (40, 30))[0], frames(1)[0]])
        assert [m.shape for m in mixed] == [(30, 40), (48, 64)]


def test_checkpoint_on_the_onnx_backend_is_exported_on_the_fly(trained_like):
    model, root = trained_like
    seg = load_segmenter(root / "run", backend="onnx", threads=1)
    assert isinstance(seg, OnnxSegmenter) and seg.image_size == (640, 480)
    assert seg.metadata["config"] == model.config


def test_mirror_averaging_is_the_mean_of_both_passes_and_mirror_equivariant(trained_like):
    """Against the torch model's own logits: mirror averaging is the mean of the frame's logits and the
    mirrored frame's logits flipped back, on both backends, and mirroring the frame mirrors the mask."""
    model, root = trained_like
    batch = frames(3, seed=4)
    x = torch.from_numpy(batch).permute(0, 3, 1, 2).float() / 255.0
    with torch.no_grad():
        mean = 0.5 * (model(x) + model(x.flip(dims=[3])).flip(dims=[3])).numpy()
    expected = (mean[:, 1] > mean[:, 0]).astype(np.uint8)
    decided = np.abs(mean[:, 1] - mean[:, 0]) > 1e-4
    plain = load_segmenter(root / "model.onnx", threads=1).predict_batch(batch)
    segs = [load_segmenter(root / "run", backend="torch", threads=1, mirror=True),
            load_segmenter(root / "model.onnx", backend="onnx", threads=1, mirror=True)]  # fmt: skip
    for seg in segs:
        assert seg.mirror
        masks = seg.predict_batch(batch)
        np.testing.assert_array_equal(masks[decided], expected[decided])
        assert (masks != plain).any()  # the second pass changes the answer, so the check means something
        for img, mask in zip(batch, masks, strict=True):
            np.testing.assert_array_equal(seg.predict(np.ascontiguousarray(img[:, ::-1]))[:, ::-1], mask)
    onnx_seg = segs[1]
    mask, prob = onnx_seg.predict_with_confidence(batch[0])
    np.testing.assert_array_equal(mask, onnx_seg.predict(batch[0]))
    z = mean[0, 1] - mean[0, 0]
    np.testing.assert_allclose(prob, 1.0 / (1.0 + np.exp(-z)), atol=1e-5)
    mirrored_mask, mirrored_prob = onnx_seg.predict_with_confidence(np.ascontiguousarray(batch[0][:, ::-1]))
    np.testing.assert_array_equal(mirrored_mask[:, ::-1], mask)
    np.testing.assert_array_equal(mirrored_prob[:, ::-1], prob)


def test_mirror_off_is_one_pass(trained_like):
    _, root = trained_like
    seg = load_segmenter(root / "model.onnx", threads=1)
    assert not seg.mirror
    img = frames(1, seed=5)[0]
    mask, prob = seg.predict_with_confidence(img)
    logits, graph_mask = seg.session.run(["logits", "mask"], {"image": img[None]})
    np.testing.assert_array_equal(mask, graph_mask[0])
    np.testing.assert_array_equal(seg.predict(img), graph_mask[0])
    z = logits[0, 1] - logits[0, 0]
    np.testing.assert_allclose(prob, 1.0 / (1.0 + np.exp(-z)), atol=1e-6)


def test_mirror_is_for_networks_only():
    pytest.importorskip("floorline.segmentation.classic")
    with pytest.raises(SegmentationInputError, match="classic segmenter has none"):
        load_segmenter("classic", mirror=True)
    with pytest.raises(SegmentationInputError, match="mirror must be True or False"):
        load_segmenter("init:fast", mirror="yes")


def test_init_spec():
    seg = load_segmenter("init:fast@0.25", backend="torch", threads=1)
    assert seg.model.config["name"] == "fast" and seg.model.width == 0.25
    assert seg.name == "init:fast@0.25"
    assert seg.predict(frames(1)[0]).shape == (48, 64)
    assert load_segmenter("init:unet@0.0625", backend="torch").model.width == 0.0625


def test_default_model(trained_like, monkeypatch, tmp_path):
    _, root = trained_like
    monkeypatch.setattr(runtime, "DEFAULT_MODEL_PATH", tmp_path / "absent.onnx")
    with pytest.raises(ModelFileError, match="bundled default model is not installed"):
        load_segmenter("default")
    monkeypatch.setattr(runtime, "DEFAULT_MODEL_PATH", root / "model.onnx")
    assert isinstance(load_segmenter("default", threads=1), OnnxSegmenter)


def test_classic_is_delegated():
    pytest.importorskip("floorline.segmentation.classic")
    seg = load_segmenter("classic")
    img = np.zeros((48, 64, 3), dtype=np.uint8)
    img[24:] = (120, 110, 100)
    mask = seg.predict(img)
    assert mask.shape == (48, 64) and mask.dtype == np.uint8


@pytest.mark.parametrize(
    ("spec", "kw", "error", "needle"),
    [
        ("init:resnet", {}, SegmentationInputError, "valid names: segnet, unet, fcn32s, fast"),
        ("init:fast@wide", {}, SegmentationInputError, "bad width"),
        ("init:fast", {"backend": "tensorrt"}, SegmentationInputError, "unknown backend"),
        ("init:fast", {"threads": 0}, SegmentationInputError, "threads"),
        ("no/such/run", {}, ModelFileError, "no such model file or run folder"),
        ("no/such/model.onnx", {}, ModelFileError, "no such ONNX file"),
    ],
)
def test_bad_specs(spec, kw, error, needle):
    with pytest.raises(error, match=needle) as info:
        load_segmenter(spec, **kw)
    assert isinstance(info.value, InputError)


def test_bad_model_files(trained_like, tmp_path):
    _, root = trained_like
    with pytest.raises(SegmentationInputError, match="only with the onnx backend"):
        load_segmenter(root / "model.onnx", backend="torch")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"definitely not protobuf" * 5)
    with pytest.raises(ModelFileError, match="not a loadable ONNX model") as info:
        load_segmenter(junk)
    assert "junk.onnx" in str(info.value)
    # a valid ONNX graph that is not a segmenter
    foreign = tmp_path / "foreign.onnx"
    x = onnx.helper.make_tensor_value_info("x", onnx.TensorProto.FLOAT, [1, 3])
    y = onnx.helper.make_tensor_value_info("y", onnx.TensorProto.FLOAT, [1, 3])
    graph = onnx.helper.make_graph([onnx.helper.make_node("Relu", ["x"], ["y"])], "g", [x], [y])
    onnx.save(onnx.helper.make_model(graph, opset_imports=[onnx.helper.make_opsetid("", 17)]), foreign)
    with pytest.raises(ModelFileError, match="not a floorline segmentation graph"):
        load_segmenter(foreign)
    bad_pt = tmp_path / "bad.pt"
    bad_pt.write_bytes(b"garbage")
    with pytest.raises(ModelFileError, match="not a readable checkpoint"):
        load_segmenter(bad_pt, backend="torch")


@pytest.mark.parametrize(
    "img",
    [
        np.zeros((48, 64), np.uint8),
        np.zeros((48, 64, 4), np.uint8),
        np.zeros((48, 64, 3), np.float32),
        [1, 2],
    ],
)
def test_bad_images(trained_like, img):
    _, root = trained_like
    for seg in (load_segmenter(root / "run", backend="torch"), load_segmenter(root / "model.onnx")):
        with pytest.raises(SegmentationInputError, match="HxWx3 uint8"):
            seg.predict(img)

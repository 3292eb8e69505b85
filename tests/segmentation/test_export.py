"""ONNX export: max-unpooling exports with the dynamo exporter and onnxruntime agrees with torch."""

from __future__ import annotations

import json

import numpy as np
import onnxruntime as ort
import pytest
import torch

from floorline.errors import InputError
from floorline.segmentation.export import DeployModule, export_onnx
from floorline.segmentation.models import create_model


@pytest.fixture(scope="module")
def tiny_segnet_onnx(tmp_path_factory):
    torch.manual_seed(3)
    model = create_model("segnet", width=0.0625, input_size=(64, 32))
    model.train()
    with torch.no_grad():  # give BatchNorm running statistics, so eval-mode outputs vary over the image
        for _ in range(3):
            model(torch.rand(4, 3, 32, 64))
    model.eval()
    path = tmp_path_factory.mktemp("export") / "segnet.onnx"
    diff = export_onnx(model, path, input_size=(80, 40))
    return model, path, diff


def test_segnet_exports_and_matches_torch(tiny_segnet_onnx):
    model, path, diff = tiny_segnet_onnx
    assert 0.0 <= diff < 1e-4
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (inp,) = session.get_inputs()
    assert (inp.name, inp.type, inp.shape) == ("image", "tensor(uint8)", [1, 40, 80, 3])
    assert [o.name for o in session.get_outputs()] == ["logits", "mask"]
    # (the dynamo exporter lowers max_unpool2d to a ScatterND of the pooled values at their indices)
    meta = json.loads(session.get_modelmeta().custom_metadata_map["floorline"])
    assert meta["config"] == model.config and meta["image_size"] == [80, 40]

    # an independent frame, and the torch model fed the way the deployed graph documents
    frame = np.random.default_rng(5).integers(0, 256, size=(1, 40, 80, 3), dtype=np.uint8)
    logits, mask = session.run(None, {"image": frame})
    x = torch.from_numpy(frame).permute(0, 3, 1, 2).float() / 255.0
    with torch.no_grad():
        ref = model(x).numpy()
    np.testing.assert_allclose(logits, ref, atol=1e-4, rtol=1e-4)
    assert logits.std() > 1e-3  # not a constant output
    decided = np.abs(ref[:, 1] - ref[:, 0]) > 1e-3
    np.testing.assert_array_equal(mask[decided], ref.argmax(axis=1)[decided])
    assert mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 1}


def test_fast_model_exports(tmp_path):
    torch.manual_seed(4)
    model = create_model("fast", width=0.5, input_size=(80, 60))
    diff = export_onnx(model, tmp_path / "fast.onnx", input_size=(160, 120))
    assert diff < 1e-4
    assert model.training  # the caller's mode is restored


def test_deploy_module_is_the_documented_function():
    torch.manual_seed(6)
    model = create_model("fast", width=0.5, input_size=(32, 24)).eval()
    frame = torch.randint(0, 256, (2, 24, 32, 3), dtype=torch.uint8)
    with torch.no_grad():
        logits, mask = DeployModule(model)(frame)
        ref = model(frame.permute(0, 3, 1, 2).float() / 255.0)
    torch.testing.assert_close(logits, ref)
    assert torch.equal(mask, ref.argmax(1).to(torch.uint8))


@pytest.mark.parametrize("size", [(4, 4), "640x480", None])
def test_bad_export_size(tmp_path, size):
    model = create_model("fast", width=0.5, input_size=(32, 24))
    with pytest.raises(InputError, match="input_size"):
        export_onnx(model, tmp_path / "x.onnx", input_size=size)


def _perturbed(monkeypatch, fraction: float, size: float = 0.5):
    """Make the ONNX side of the check return torch's logits with ``fraction`` of them moved by ``size``
    (as a max-unpooling near-tie that rounds the other way moves a value to a neighbouring pixel)."""
    import floorline.segmentation.export as export_mod

    real = export_mod.run_onnx_logits

    def fake(path, frame, threads=2):
        got = real(path, frame, threads)
        flat = got.reshape(-1)
        n = max(1, round(fraction * flat.size))
        flat[np.random.default_rng(0).choice(flat.size, n, replace=False)] += size
        return got

    monkeypatch.setattr(export_mod, "run_onnx_logits", fake)


def test_segnet_check_tolerates_rare_unpooling_flips_only(tmp_path, monkeypatch):
    from floorline.segmentation.errors import ExportError

    torch.manual_seed(3)
    segnet = create_model("segnet", width=0.0625, input_size=(64, 32)).eval()
    fast = create_model("fast", width=0.5, input_size=(64, 48)).eval()
    assert segnet.index_sensitive and not fast.index_sensitive
    _perturbed(monkeypatch, fraction=0.0004)
    # a few logits off by 0.5: the reported max shows it, SegNet passes, a continuous network does not
    assert export_onnx(segnet, tmp_path / "s.onnx", input_size=(64, 32)) == pytest.approx(0.5, abs=0.01)
    with pytest.raises(ExportError, match=r"differ from torch by 0\.5"):
        export_onnx(fast, tmp_path / "f.onnx", input_size=(64, 48))
    # widespread differences fail SegNet too, with the percentile and the class agreement named
    _perturbed(monkeypatch, fraction=0.05)
    with pytest.raises(ExportError, match=r"99th percentile.*of pixels agree"):
        export_onnx(segnet, tmp_path / "s2.onnx", input_size=(64, 32))

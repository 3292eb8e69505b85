"""Fine-tuning from a base model: the ONNX import of the bundled model, L2-SP, frozen BatchNorm, resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from seg_synthetic import write_dataset

from floorline.dataset import Dataset
from floorline.errors import InputError
from floorline.segmentation.data import NO_AUGMENT, SegmentationFrames
from floorline.segmentation.errors import ModelFileError
from floorline.segmentation.export import DeployModule, export_onnx, run_onnx_logits
from floorline.segmentation.finetune import FinetuneConfig, finetune, load_base_model, model_from_onnx
from floorline.segmentation.models import create_model, save_checkpoint
from floorline.segmentation.runtime import DEFAULT_MODEL_PATH, OnnxSegmenter, TorchSegmenter

SMALL = {"width": 0.25, "input_size": (64, 48)}


def _logits(model, frame: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        return DeployModule(model).eval()(torch.from_numpy(frame))[0].numpy()


def _randomise_batchnorm(model: torch.nn.Module, seed: int) -> None:
    """Running statistics and affine parameters far from their initial values, so folding matters."""
    g = torch.Generator().manual_seed(seed)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            n = m.num_features
            m.running_mean.copy_(torch.randn(n, generator=g) * 0.5)
            m.running_var.copy_(torch.rand(n, generator=g) * 2.0 + 0.2)
            with torch.no_grad():
                m.weight.copy_(torch.rand(n, generator=g) + 0.5)
                m.bias.copy_(torch.randn(n, generator=g) * 0.3)


def test_bundled_model_runs_and_its_torch_rebuild_computes_the_same_masks():
    """The bundled default_model.onnx loads and segments a frame; the rebuilt torch model agrees with it."""
    onnx_seg = OnnxSegmenter(DEFAULT_MODEL_PATH)
    model = load_base_model("default")
    assert model.num_parameters() == onnx_seg.parameters
    rng = np.random.default_rng(3)
    # a smooth frame (floor-like bottom, wall-like top) and a noise frame
    smooth = np.zeros((480, 640, 3), np.uint8)
    smooth[:240] = (200, 200, 190)
    smooth[240:] = (120, 80, 40)
    noise = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    torch_seg = TorchSegmenter(model)
    for frame in (smooth, noise):
        a, b = onnx_seg.predict(frame), torch_seg.predict(frame)
        assert a.shape == (480, 640) and set(np.unique(a)) <= {0, 1}
        assert np.mean(a == b) > 0.999
        ref = run_onnx_logits(DEFAULT_MODEL_PATH, frame[None])
        got = _logits(model, frame[None])
        # The column head's logits are log-probabilities, and P(drivable) is one minus a cumulative sum:
        # where it is ~1e-5, float32 cancellation alone moves its log by ~0.1 (the torch checkpoint the
        # file was exported from differs from the graph as much there). Compare probabilities, and
        # logits where both classes are at least 1e-3 likely.
        p_got, p_ref = np.exp(got), np.exp(ref)
        assert np.max(np.abs(p_got - p_ref)) < 1e-4
        sure = (p_ref.min(axis=1, keepdims=True) >= 1e-3).repeat(2, axis=1)
        assert sure.any() and np.max(np.abs(got - ref)[sure]) < 1e-3 * max(1.0, np.max(np.abs(ref)))
    # the smooth frame's bottom is floor, its top is not
    m = onnx_seg.predict(smooth)
    assert m[-20:].mean() > 0.9 and m[:20].mean() < 0.1


def test_onnx_import_recovers_the_original_torch_function(tmp_path: Path):
    """Export a model whose BatchNorms are far from identity, import the graph: the same logits as the original."""
    for head in ("column", "pixel"):
        torch.manual_seed(0)
        original = create_model("fast", head=head, **SMALL).eval()
        _randomise_batchnorm(original, 1)
        path = tmp_path / f"{head}.onnx"
        export_onnx(original, path, (64, 48))
        rebuilt = model_from_onnx(path)
        assert rebuilt.config == original.config
        frame = np.random.default_rng(2).integers(0, 256, (1, 48, 64, 3), dtype=np.uint8)
        ref = _logits(original, frame)
        np.testing.assert_allclose(_logits(rebuilt, frame), ref, atol=1e-4 * max(1.0, np.abs(ref).max()))


def test_onnx_import_refuses_a_foreign_file(tmp_path: Path):
    bad = tmp_path / "x.onnx"
    bad.write_bytes(b"not onnx")
    with pytest.raises(ModelFileError):
        model_from_onnx(bad)
    with pytest.raises(ModelFileError):
        load_base_model(tmp_path / "missing.pt")


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Dataset:
    path = tmp_path_factory.mktemp("ft") / "ds"
    write_dataset(path, worlds=(("a", "train"), ("b", "train")), frames_per_world=6)
    return Dataset.open(path)


def _frames(ds: Dataset) -> SegmentationFrames:
    return SegmentationFrames(ds, [f.id for f in ds.frames], SMALL["input_size"], NO_AUGMENT, seed=0)


def _base(seed: int = 0):
    torch.manual_seed(seed)
    m = create_model("fast", **SMALL)
    _randomise_batchnorm(m, seed + 10)
    return m.eval()


def test_l2sp_pulls_towards_the_base_and_batchnorm_statistics_stay_frozen(synthetic: Dataset):
    cfg = FinetuneConfig(epochs=3, batch_size=4, lr=3e-3, augment=None, threads=1)
    free, held = _base(), _base()
    stats = {k: v.clone() for k, v in free.state_dict().items() if "running" in k}
    r_free = finetune(
        free, _frames(synthetic), FinetuneConfig(**{**cfg.to_dict(), "l2sp": 0.0}), progress=False
    )
    r_held = finetune(
        held, _frames(synthetic), FinetuneConfig(**{**cfg.to_dict(), "l2sp": 50.0}), progress=False
    )
    assert r_free.l2sp_distance > 0
    assert r_held.l2sp_distance < 0.5 * r_free.l2sp_distance
    for k, v in free.state_dict().items():
        if "running" in k:
            assert torch.equal(v, stats[k]), k
    # the fit got better on the training frames without the penalty
    assert r_free.history[-1]["cross_entropy"] < r_free.history[0]["cross_entropy"]


def test_replay_frames_join_every_step(synthetic: Dataset):
    cfg = FinetuneConfig(epochs=1, batch_size=4, augment=None, replay_per_batch=2, threads=1)
    r = finetune(_base(), _frames(synthetic), cfg, replay=_frames(synthetic), progress=False)
    assert r.steps == 3 and r.replay_frames == 12
    assert r.frames_seen == 12 + 3 * 2


def test_interrupted_finetune_resumes_to_the_same_weights(synthetic: Dataset, tmp_path: Path):
    cfg = FinetuneConfig(epochs=3, batch_size=4, threads=1)
    straight = _base()
    finetune(straight, _frames(synthetic), cfg, progress=False)

    class Stop(Exception):
        pass

    def stop_at(step: int) -> None:
        if step == 5:  # in the second epoch (3 steps per epoch)
            raise Stop

    state = tmp_path / "state.pt"
    interrupted = _base()
    with pytest.raises(Stop):
        finetune(interrupted, _frames(synthetic), cfg, state_path=state, progress=False, on_step=stop_at)
    assert state.is_file()
    resumed = _base()
    r = finetune(resumed, _frames(synthetic), cfg, state_path=state, progress=False)
    assert [h["epoch"] for h in r.history] == [1, 2, 3]
    for (k, a), b in zip(straight.state_dict().items(), resumed.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-6, msg=k)
    with pytest.raises(InputError, match="other settings"):
        finetune(
            _base(),
            _frames(synthetic),
            FinetuneConfig(epochs=4, batch_size=4),
            state_path=state,
            progress=False,
        )


def test_base_model_from_a_checkpoint(tmp_path: Path):
    m = _base()
    save_checkpoint(tmp_path / "run" / "best.pt", m)
    loaded = load_base_model(tmp_path / "run")
    for a, b in zip(m.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)

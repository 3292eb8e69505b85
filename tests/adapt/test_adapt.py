"""``floorline adapt``: the held-out split, the run folder, interruption, and the gain on a tiny site."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from floorline.adapt import AdaptConfig, adapt_site, frames_for_duration, score_frames, split_site
from floorline.cli import cli
from floorline.dataset import Dataset, DatasetWriter, Frame, FrameRecord
from floorline.errors import InputError
from floorline.rig import RigConfig
from floorline.segmentation.errors import ModelFileError
from floorline.segmentation.runtime import load_segmenter


def small_rig(width: int, height: int) -> RigConfig:
    """The default rig with a smaller camera of the same field of view."""
    rig = RigConfig()
    cam = rig.camera.model().scaled(width, height)
    c = replace(rig.camera, width=width, height=height, fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy)
    return replace(rig, camera=c)


# --- the split ----------------------------------------------------------------------------------


def _rec(i: int, t: float, pose, world: str = "w") -> FrameRecord:
    return FrameRecord(id=i, stamp=t, world=world, pose=tuple(float(v) for v in pose), split="train")


def test_split_holds_out_the_last_robot_time_and_drops_near_duplicates():
    # world w: 10 frames along a line 1.5 m apart, one early frame revisits the last pose
    recs = [_rec(i, 10.0 * i, (1.5 * i, 0.0, 0.0)) for i in range(10)]
    recs[2] = _rec(2, 20.0, (13.4, 0.1, 0.3))  # 0.1 m and 17° from frame 9's pose (13.5, 0, 0)
    recs.append(_rec(10, 25.0, (13.5, 0.0, math.pi)))  # same place, opposite heading: a different view
    # world v: its own time line
    recs += [_rec(20 + i, float(i), (0.0, float(i), 0.0), world="v") for i in range(4)]
    s = split_site(recs, holdout_fraction=0.25, guard_m=1.0, guard_deg=60.0)
    # w spans 0..90 s: held out from 67.5 s on = frames 7, 8, 9; v spans 0..3 s: frame 23 (at 3 s ≥ 2.25 s)
    assert s.heldout_ids == (7, 8, 9, 23)
    assert s.dropped_ids == (2,)
    assert set(s.train_ids) == {0, 1, 3, 4, 5, 6, 10, 20, 21, 22}
    assert not set(s.train_ids) & set(s.heldout_ids)


def test_split_needs_training_frames():
    recs = [_rec(i, float(i), (0.0, 0.0, 0.0)) for i in range(4)]
    with pytest.raises(InputError, match="no training frames"):
        split_site(recs, 0.25, guard_m=1.0, guard_deg=60.0)


# --- a dataset site (as from import-bag), a small base model ------------------------------------

SIZE = (64, 48)


def _write_site(path: Path, n: int = 16, with_gt: bool = True) -> Path:
    """A dataset of synthetic frames: a floor below a horizon, blocks standing on it; labels = truth."""
    rng = np.random.default_rng(0)
    w, h = SIZE
    rows = np.arange(h)[:, None]
    with DatasetWriter(path, small_rig(w, h), {"source": "synthetic adapt test"}) as writer:
        for i in range(n):
            horizon = int(rng.integers(12, 18))
            boundary = np.full(w, horizon)
            c0 = int(rng.integers(0, w - 16))
            boundary[c0 : c0 + 16] = int(rng.integers(24, 34))
            gt = (rows >= boundary[None, :]).astype(np.uint8)
            image = np.where(gt[..., None] == 1, (150, 60, 160), (60, 170, 60)).astype(np.float64)
            image += rng.normal(0.0, 8.0, image.shape)
            writer.add(
                Frame(
                    image=np.clip(image, 0, 255).astype(np.uint8),
                    label=gt.copy(),
                    scan=np.full(8, np.inf, np.float32),
                    world="bag",
                    pose=(1.5 * i, 0.0, 0.0),
                    stamp=0.5 * i,
                    gt=gt if with_gt else None,
                )
            )
    return path


def test_scoring_a_real_robot_dataset_has_no_ground_truth_metrics(tmp_path: Path):
    ds = Dataset.open(_write_site(tmp_path / "bag", n=4, with_gt=False))

    class Echo:  # predicts the weak label itself (labels here have no 255 pixels)
        def predict(self, rgb):
            return ds.label(next(r.id for r in ds.frames if np.array_equal(ds.image(r.id), rgb)))

    labels, gt, masks = score_frames(Echo(), ds, [0, 1, 2])
    assert labels["miou"] == 1.0 and labels["frames"] == 3 and gt is None and sorted(masks) == [0, 1, 2]


@pytest.fixture(scope="module")
def site_and_base(tmp_path_factory) -> tuple[Path, Path]:
    import torch

    from floorline.segmentation.models import create_model, save_checkpoint

    root = tmp_path_factory.mktemp("adapt")
    torch.manual_seed(0)
    base = save_checkpoint(root / "base.pt", create_model("fast", width=0.25, input_size=SIZE))
    return _write_site(root / "site"), base


def test_dataset_site_gives_a_run_folder_that_runtime_and_cli_accept(site_and_base, tmp_path: Path):
    site, base = site_and_base
    out = tmp_path / "run"
    res = CliRunner().invoke(
        cli, ["adapt", str(site), "--out", str(out), "--base", str(base), "--epochs", "2", "--json"]
    )
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["kind"] == "dataset" and report["frames"] == 16
    assert report["heldout_frames"] == 4 and report["train_frames"] == 12 and report["guard_dropped"] == 0
    assert report["guards"] == ["l2sp"]
    for name in ("model.pt", "model.onnx", "report.json", "before_after.png"):
        assert (out / name).is_file(), name
    assert json.loads((out / "report.json").read_text()) == report
    ds = Dataset.open(site)
    held = sorted(ds.frames, key=lambda r: r.stamp)[-4:]
    from floorline.labeling.metrics import ConfusionCounter

    # the report's adapted score is the exported graph scored independently on the held-out frames
    counter = ConfusionCounter()
    graph = load_segmenter(out / "model.onnx")
    for rec in held:
        counter.update(graph.predict(ds.image(rec.id)), ds.gt(rec.id))
    assert report["adapted"]["gt"]["miou"] == pytest.approx(counter.miou(), abs=1e-9)
    # `navigate --model RUN` and `bench --model RUN` resolve MODEL with load_segmenter: the run folder
    # stands for model.pt, the same weights (exported for 640x480 frames, so masks differ at the edges)
    seg = load_segmenter(out)
    for rec in held:
        assert np.mean(seg.predict(ds.image(rec.id)) == graph.predict(ds.image(rec.id))) > 0.9
    assert report["gain_gt"] == pytest.approx(report["adapted"]["gt"]["miou"] - report["base"]["gt"]["miou"])
    # an existing run folder is not overwritten without --resume
    again = CliRunner().invoke(cli, ["adapt", str(site), "--out", str(out), "--base", str(base)])
    assert again.exit_code == 2 and "--resume" in again.output
    missing = CliRunner().invoke(cli, ["adapt", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "r2")])
    assert missing.exit_code == 2 and "no such world file" in missing.output


def test_interrupted_adapt_leaves_no_model_and_resumes(site_and_base, tmp_path: Path, monkeypatch):
    import floorline.segmentation.finetune as ft

    site, base = site_and_base
    out = tmp_path / "run"
    cfg = AdaptConfig(base=str(base), epochs=3)
    real = ft.finetune

    def interrupted(*args, **kwargs):
        def stop(step: int) -> None:
            if step == 3:  # mid-run: two steps per epoch
                raise KeyboardInterrupt

        return real(*args, **{**kwargs, "on_step": stop})

    monkeypatch.setattr(ft, "finetune", interrupted)
    with pytest.raises(KeyboardInterrupt):
        adapt_site(site, out, config=cfg, progress=False)
    assert not (out / "model.pt").exists() and not (out / "model.onnx").exists()
    assert not (out / "report.json").exists()
    with pytest.raises(ModelFileError):
        load_segmenter(out)  # nothing that looks like a model
    monkeypatch.setattr(ft, "finetune", real)
    with pytest.raises(InputError, match="--resume"):
        adapt_site(site, out, config=cfg, progress=False)
    with pytest.raises(InputError, match="other settings"):
        adapt_site(site, out, config=replace(cfg, epochs=4), resume=True, progress=False)
    # a folder written before a setting existed (round 24's --overhangs) resumes with its default,
    # and refuses another value
    settings_file = out / "work" / "adapt.json"
    stored = json.loads(settings_file.read_text())
    del stored["config"]["overhang_prob"]
    settings_file.write_text(json.dumps(stored))
    with pytest.raises(InputError, match="other settings"):
        adapt_site(site, out, config=replace(cfg, overhang_prob=0.5), resume=True, progress=False)
    # one written before the floor guard existed was made without it, though the guard is on by
    # default now: it resumes only without the guard
    del stored["config"]["floor_guard"]
    settings_file.write_text(json.dumps(stored))
    assert cfg.floor_guard is True
    with pytest.raises(InputError, match="other settings"):
        adapt_site(site, out, config=cfg, resume=True, progress=False)
    cfg = replace(cfg, floor_guard=False)
    report = adapt_site(site, out, config=cfg, resume=True, progress=False)
    assert [h["epoch"] for h in report.finetune["history"]] == [1, 2, 3]
    assert (out / "model.pt").is_file() and (out / "report.json").is_file()


# --- the gain on a tiny simulated site ----------------------------------------------------------

ROOM = [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]]


def tiny_site(path: Path) -> Path:
    """A 4 × 3 m room the bundled model gets wrong: one stone texture on the floor and the walls, so
    that only geometry tells them apart, tiled obstacles (test-split textures, never trained on), dim
    light with shadows."""
    from floorline.worlds.schema import save_world, world_from_dict

    world = world_from_dict(
        {
            "name": "tiny-site",
            "walls": {"height": 1.0, "thickness": 0.1, "texture": "slate", "segments": ROOM},
            "floor": {"texture": "slate", "tile_m": 1.0},
            "obstacles": [
                {"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [2.6, 1.6, 20], "texture": "wall_tiles"},
                {
                    "shape": "cylinder",
                    "radius": 0.15,
                    "height": 0.7,
                    "pose": [1.2, 2.3, 0],
                    "texture": "wall_tiles",
                },
            ],
            "lighting": {
                "direction": [1, 0.5, 2],
                "ambient": 0.3,
                "diffuse": 0.35,
                "specular": 0.1,
                "shadows": True,
            },
            "start": [1.0, 1.0, 0.0],
            "goal": [3.5, 2.5],
        }
    )
    save_world(world, path)
    return path


def test_adapt_on_a_tiny_site_raises_heldout_miou(tmp_path: Path):
    """Collect 36 s of robot time, fine-tune the bundled model for the command's default epochs (8):
    held-out meanIoU goes up."""
    world = tiny_site(tmp_path / "world.yaml")
    rig = small_rig(160, 120)
    # Until round 19 this test fine-tuned 3 epochs. Round 19's bundled model (pasted poles) drops
    # there (0.922 -> 0.919 against the weak labels, one run); with the default 8 it gains (below)
    cfg = AdaptConfig(minutes=0.6, seed=1)
    report = adapt_site(world, tmp_path / "run", config=cfg, rig=rig, progress=False)
    site = Dataset.open(tmp_path / "run" / "site")
    # the collection is the robot-time budget: every frame within it, and as many as fit
    assert max(r.stamp for r in site.frames) <= 60 * cfg.minutes
    from floorline.worlds.schema import load_world

    n = frames_for_duration(load_world(world), rig, 60 * cfg.minutes, cfg.seed)
    assert len(site.frames) == n == report.frames
    assert report.heldout_frames >= 5 and report.train_frames >= 10
    base, adapted = report.base["labels"]["miou"], report.adapted["labels"]["miou"]
    # Since round 4 the bundled model is strong in plain rooms (0.985 on the round-3 test room, a
    # checkerboard-walled one); this dim, shadowed room of unseen textures is hard for it. Measured on
    # the 2-core CI machine kind (round 19): 0.922 -> 0.941 against the weak labels, 0.917 -> 0.941
    # against ground truth; round 10's model, 8 epochs: 0.881 -> 0.935 and 0.878 -> 0.934.
    assert base < 0.96, "the tiny site should be hard for the bundled model"
    assert adapted > base + 0.005
    assert report.adapted["gt"]["miou"] > report.base["gt"]["miou"] + 0.005


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
@pytest.mark.parametrize(
    "field, option",
    [("squeeze_prob", "--squeeze"), ("pole_prob", "--poles"), ("overhang_prob", "--overhangs")],
)
def test_adapt_refuses_an_augmentation_chance_that_is_not_a_probability(bad, field, option, tmp_path: Path):
    with pytest.raises(InputError, match="probability"):
        AdaptConfig(**{field: bad}).validate()
    res = CliRunner().invoke(
        cli, ["adapt", str(tmp_path / "w.yaml"), "--out", str(tmp_path / "r"), option, str(bad)]
    )
    assert res.exit_code == 2 and option in res.output


def test_adapt_passes_the_floor_guard_to_its_config(tmp_path: Path, monkeypatch):
    import floorline.adapt as adapt_module

    seen: list[AdaptConfig] = []

    def fake(sites, out, *, config, **kwargs):
        seen.append(config)
        raise InputError("stop here", field="test")

    monkeypatch.setattr(adapt_module, "adapt_site", fake)
    site = tmp_path / "w.yaml"
    for flag, want in (
        ([], AdaptConfig().floor_guard),
        (["--floor-guard"], True),
        (["--no-floor-guard"], False),
    ):
        res = CliRunner().invoke(cli, ["adapt", str(site), "--out", str(tmp_path / "r"), *flag])
        assert res.exit_code == 2, res.output
        assert seen[-1].floor_guard is want

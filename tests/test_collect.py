"""Wander trajectories and the collection loop, on the real simulator with small worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from floorline import dataset as dsmod
from floorline.collect import WanderConfig, WanderTrajectory, collect, parse_styles, sim_seed
from floorline.dataset import Dataset
from floorline.errors import InputError
from floorline.labeling import LabelConfig, ground_truth_mask, weak_label
from floorline.rig import RigConfig
from floorline.sim import Simulator
from floorline.worlds.schema import world_from_dict

ROOM = [[0, 0, 4, 0], [4, 0, 4, 3], [4, 3, 0, 3], [0, 3, 0, 0]]


def small_world(name: str = "tiny", segments=None, start=(1.0, 1.0, 0.0)):
    return world_from_dict(
        {
            "name": name,
            "walls": {"height": 1.0, "thickness": 0.1, "texture": "plaster", "segments": segments or ROOM},
            "floor": {"texture": "wood", "tile_m": 1.0},
            "obstacles": [
                {"shape": "box", "size": [0.5, 0.5, 0.6], "pose": [2.6, 1.6, 20], "color": [0.7, 0.2, 0.2]},
                {
                    "shape": "cylinder",
                    "radius": 0.15,
                    "height": 0.7,
                    "pose": [1.2, 2.3, 0],
                    "color": [0.2, 0.3, 0.8],
                },
            ],
            "lighting": {
                "direction": [1, 0.5, 2],
                "ambient": 0.6,
                "diffuse": 0.5,
                "specular": 0.1,
                "shadows": False,
            },
            "start": [start[0], start[1], math.degrees(start[2])],
            "goal": [3.5, 2.5],
        }
    )


def small_rig() -> RigConfig:
    """A 160x120 camera (same field of view as the default) keeps renders cheap."""
    from dataclasses import replace

    cam = RigConfig().camera.model().scaled(160, 120)
    c = replace(RigConfig().camera, width=160, height=120, fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy)
    return RigConfig(camera=c)


def test_wander_poses_are_collision_free_and_varied():
    world, rig = small_world(), RigConfig()
    cfg = WanderConfig()
    sim = Simulator(world, rig, seed=0)
    traj = iter(WanderTrajectory(sim, world, rig, np.random.default_rng(1), cfg))
    poses, stamps, ahead = [], [], []
    for _ in range(60):
        p = next(traj)
        sim.set_pose(p.pose)
        assert sim.clearance() >= rig.robot.radius_m + cfg.margin_m - 1e-9
        poses.append(p.pose)
        stamps.append(p.stamp)
        r = sim.scan()
        centre = np.abs(rig.lidar.angles()) < math.radians(5)
        ahead.append(np.nanmin(np.where(np.isfinite(r[centre]), r[centre], np.nan)))
    poses = np.array(poses)
    assert np.all(np.diff(stamps) > 0)
    # Headings cover the circle; positions cover the room; the surface ahead is seen at many distances.
    hist, _ = np.histogram(poses[:, 2], bins=8, range=(-math.pi, math.pi))
    assert np.count_nonzero(hist) >= 7
    assert np.ptp(poses[:, 0]) > 2.0 and np.ptp(poses[:, 1]) > 1.5
    ahead = np.array(ahead)
    assert np.nanmin(ahead) < 1.0 and np.nanmax(ahead) > 2.5
    # Drives: some consecutive frames are a short move apart (not teleports).
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert np.count_nonzero((steps > 0.07) & (steps < 0.7)) >= 10


def test_anchors_stay_in_the_starts_room():
    # A full wall at x = 2 splits the room; the robot starts in the left half and cannot reach the right.
    world = small_world(segments=[*ROOM, [2, 0, 2, 3]], start=(1.0, 1.0, 0.0))
    rig = RigConfig()
    sim = Simulator(world, rig, seed=0)
    traj = iter(WanderTrajectory(sim, world, rig, np.random.default_rng(0), WanderConfig()))
    xs = [next(traj).pose[0] for _ in range(40)]
    assert max(xs) < 2.0


def test_no_free_space_is_an_input_error():
    world = small_world(
        segments=[[0, 0, 0.3, 0], [0.3, 0, 0.3, 0.3], [0.3, 0.3, 0, 0.3], [0, 0.3, 0, 0]],
        start=(0.15, 0.15, 0),
    )
    rig = RigConfig()
    sim = Simulator(world, rig, seed=0)
    with pytest.raises(InputError, match="no free space"):
        next(iter(WanderTrajectory(sim, world, rig, np.random.default_rng(0), WanderConfig())))


def _arrays(path):
    ds = Dataset.open(path)
    return ds, [(ds.image(f.id), ds.label(f.id), ds.gt(f.id), ds.scan(f.id), f.pose) for f in ds.frames]


def test_collect_is_deterministic_and_labels_match(tmp_path):
    rig = small_rig()
    worlds = [small_world("a"), small_world("b", start=(3.0, 0.6, 1.0))]
    res = collect(worlds, rig, tmp_path / "one", frames_per_world=3, split="test", seed=5, progress=False)
    assert res.frames == res.written == 6
    collect(worlds, rig, tmp_path / "two", frames_per_world=3, split="test", seed=5, progress=False)
    collect(worlds, rig, tmp_path / "other", frames_per_world=3, split="test", seed=6, progress=False)
    ds, one = _arrays(tmp_path / "one")
    _, two = _arrays(tmp_path / "two")
    _, other = _arrays(tmp_path / "other")
    for a, b in zip(one, two):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
    assert any(a[4] != b[4] for a, b in zip(one, other))
    assert [f.world for f in ds.frames] == ["a"] * 3 + ["b"] * 3
    assert {f.split for f in ds.frames} == {"test"}
    assert ds.meta["collect"]["seed"] == 5 and ds.meta["label"]["project_at"] == "contact"
    # Independent check: re-render each stored pose; the stored gt is the simulator's free space there and
    # the stored label is the weak label of the stored scan.
    sim = Simulator(worlds[0], rig, seed=sim_seed(5, 0))  # the same textures as the collection's simulator
    for img, label, gt, scan, pose in one[:3]:
        sim.set_pose(pose)
        r = sim.render()
        np.testing.assert_array_equal(gt, ground_truth_mask(r.floor))
        np.testing.assert_array_equal(img, r.rgb)
        np.testing.assert_array_equal(label, weak_label(scan, rig, LabelConfig()))
        assert sim.clearance() >= rig.robot.radius_m
    sim.close()


def test_interrupted_collect_resumes_to_the_same_dataset(tmp_path, monkeypatch):
    rig = small_rig()
    worlds = [small_world("a"), small_world("b", start=(3.0, 0.6, 1.0))]
    collect(worlds, rig, tmp_path / "full", frames_per_world=2, seed=2, progress=False)

    real_append = dsmod.DatasetWriter._append_line
    calls = {"n": 0}

    def dying_append(self, line):
        calls["n"] += 1
        if calls["n"] == 3:  # frame 2 (world b's first) has its files but never gets its line
            raise KeyboardInterrupt
        real_append(self, line)

    monkeypatch.setattr(dsmod.DatasetWriter, "_append_line", dying_append)
    with pytest.raises(KeyboardInterrupt):
        collect(worlds, rig, tmp_path / "cut", frames_per_world=2, seed=2, progress=False)
    monkeypatch.setattr(dsmod.DatasetWriter, "_append_line", real_append)
    assert len(Dataset.open(tmp_path / "cut")) == 2
    with pytest.raises(InputError, match="--resume"):
        collect(worlds, rig, tmp_path / "cut", frames_per_world=2, seed=2, progress=False)
    with pytest.raises(InputError, match="collect"):
        collect(worlds, rig, tmp_path / "cut", frames_per_world=3, seed=2, progress=False, resume=True)
    res = collect(worlds, rig, tmp_path / "cut", frames_per_world=2, seed=2, progress=False, resume=True)
    assert (res.frames, res.written) == (4, 2)
    _, full = _arrays(tmp_path / "full")
    _, cut = _arrays(tmp_path / "cut")
    assert len(cut) == 4
    for a, b in zip(full, cut):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_bad_arguments():
    with pytest.raises(InputError, match="--frames-per-world"):
        collect([small_world()], RigConfig(), "/nonexistent/x", frames_per_world=0, progress=False)
    with pytest.raises(InputError, match="--split"):
        collect(
            [small_world()], RigConfig(), "/nonexistent/x", frames_per_world=1, split="dev", progress=False
        )
    assert parse_styles("mixed") == ["office", "home", "corridor"]
    assert parse_styles("home, corridor") == ["home", "corridor"]
    with pytest.raises(InputError, match="--style"):
        parse_styles("castle")

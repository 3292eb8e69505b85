"""CLI behaviour of issue 12 item 2: SIGINT, --force, full disks, partial folders, .bag folder names."""

from __future__ import annotations

import errno
import json
import os

import cv2
import numpy as np
from click.testing import CliRunner

from floorline.cli import cli


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def test_sigint_exits_130(monkeypatch, tmp_path):
    import floorline.worlds.generator as gen

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(gen, "generate_world", interrupted)
    res = run("world", "generate", "--style", "office", "--seed", "1", "--out", tmp_path / "w.yaml")
    assert res.exit_code == 130
    assert res.stderr.strip() == "floorline: interrupted" and "Aborted" not in res.output


def test_world_generate_refuses_overwrite_unless_force(tmp_path):
    out = tmp_path / "w.yaml"
    assert run("world", "generate", "--style", "office", "--seed", "1", "--out", out).exit_code == 0
    first = out.read_bytes()
    res = run("world", "generate", "--style", "home", "--seed", "2", "--out", out)
    assert res.exit_code == 2 and "--force" in res.stderr and out.read_bytes() == first
    assert run("world", "generate", "--style", "home", "--seed", "2", "--out", out, "--force").exit_code == 0
    assert out.read_bytes() != first


def test_world_generate_on_full_disk_is_one_line(tmp_path, monkeypatch):
    real = os.replace

    def full(src, dst):
        if str(dst).endswith("w.yaml"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", full)
    res = run("world", "generate", "--style", "office", "--seed", "1", "--out", tmp_path / "w.yaml")
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert "No space left on device" in lines[0] and "w.yaml" in lines[0]


def test_segment_skips_a_zero_byte_png_and_fails_at_the_end(tmp_path):
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    for name in ("a", "c"):
        cv2.imwrite(str(imgs / f"{name}.png"), np.full((48, 64, 3), 120, np.uint8))
    (imgs / "b.png").write_bytes(b"")
    res = run("segment", "classic", imgs, "--out", tmp_path / "seg", "--json")
    assert res.exit_code == 2
    assert "skipped" in res.stderr and "b.png" in res.stderr
    summary = json.loads(res.stdout)
    assert summary["frames"] == 2 and summary["skipped"] == [str(imgs / "b.png")]
    assert sorted(p.name for p in (tmp_path / "seg").iterdir()) == [
        "a_mask.png", "a_overlay.png", "c_mask.png", "c_overlay.png",
    ]  # fmt: skip


def test_bag_folder_named_dot_bag_round_trips_and_a_failed_import_can_be_retried(tmp_path):
    from floorline.dataset import DatasetWriter, Frame
    from floorline.rig import RigConfig

    rig = RigConfig.from_dict({"camera": {"width": 64, "height": 48, "hfov_deg": 80}})
    ds = tmp_path / "ds"
    with DatasetWriter(ds, rig) as w:
        for i in range(3):
            w.add(Frame(np.zeros((48, 64, 3), np.uint8), np.ones((48, 64), np.uint8),
                        np.full(rig.lidar.n_beams, 2.0, np.float32), "w", (0.1 * i, 0.0, 0.0), stamp=0.1 * i))  # fmt: skip
    bag = tmp_path / "run.bag"
    res = run("export-bag", ds, "--out", bag)
    assert res.exit_code == 0, res.output  # read back without mistaking the folder for a ROS 1 file
    rig.save(tmp_path / "rig.yaml")
    imp = tmp_path / "imp"
    base = ["import-bag", bag, "--out", imp, "--scan-topic", "/scan", "--rig", tmp_path / "rig.yaml"]
    res = run(*base, "--image-topic", "/nope")
    assert res.exit_code == 2 and not imp.exists()  # no 0-frame dataset left to refuse the retry
    res = run(*base, "--image-topic", "/camera/image_raw")
    assert res.exit_code == 0, res.output
    assert len((imp / "frames.jsonl").read_text().splitlines()) == 3
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []

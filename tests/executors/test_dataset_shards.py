"""Sharded collection: one shard per world, merged into the dataset a single process writes."""

from __future__ import annotations

import json

import exec_tasks
import pytest
from click.testing import CliRunner
from exec_tasks import small_rig, small_world, tree

from floorline.cli import cli
from floorline.collect import collect
from floorline.dataset import Dataset
from floorline.dataset_shards import merge_shards

FPW = 3


def _worlds():
    return [small_world("a"), small_world("b", start=(3.0, 0.6, 1.0))]


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """The single-process dataset, the reference every sharded run must reproduce byte for byte."""
    out = tmp_path_factory.mktemp("single") / "ds"
    collect(_worlds(), small_rig(), out, frames_per_world=FPW, seed=4, progress=False)
    return out


@pytest.mark.parametrize("shared_disk", [None, False])
def test_sharded_collect_equals_single_process(tmp_path, single, shared_disk):
    out = tmp_path / "ds"
    res = collect(_worlds(), small_rig(), out, frames_per_world=FPW, seed=4, progress=False,
                  executor="local", workers=2, shared_disk=shared_disk)  # fmt: skip
    assert (res.frames, res.written, res.failed) == (2 * FPW, 2 * FPW, [])
    assert not (out / ".shards").exists()  # merged and cleaned up
    assert tree(out) == tree(single)  # frames.jsonl, meta.json, every image, label, gt and scan


def test_a_crashed_world_is_reported_and_resume_finishes(tmp_path, single, monkeypatch):
    flag = tmp_path / "crash-now"
    flag.touch()
    monkeypatch.setenv("FLOORLINE_TEST_CRASH", str(flag))
    worlds = [small_world("a"), small_world("bad", start=(3.0, 0.6, 1.0)), small_world("c")]
    out = tmp_path / "ds"
    kw = dict(frames_per_world=2, seed=4, progress=False, executor="local", workers=2,
              simulator_factory=exec_tasks.crashing_simulator)  # fmt: skip
    res = collect(worlds, small_rig(), out, **kw)
    assert [(f["index"], f["world"], f["kind"]) for f in res.failed] == [(1, "bad", "crashed")]
    assert "exited with code 11" in res.failed[0]["reason"]
    ds = Dataset.open(out)  # a valid dataset of the worlds before the failed one
    assert [f.world for f in ds.frames] == ["a", "a"]
    assert len(list((out / ".shards").glob("00002-c/images/*.png"))) == 2  # world c finished, kept
    flag.unlink()
    res = collect(worlds, small_rig(), out, resume=True, **kw)
    assert res.failed == [] and res.frames == 6
    ref = tmp_path / "ref"
    collect(worlds, small_rig(), ref, frames_per_world=2, seed=4, progress=False)
    assert tree(out) == tree(ref)


def test_merge_shards_gives_unique_ids_and_counts(tmp_path, single):
    a, b = tmp_path / "a", tmp_path / "b"
    collect([small_world("a")], small_rig(), a, frames_per_world=2, seed=1, progress=False)
    collect([small_world("b")], small_rig(), b, frames_per_world=3, seed=2, progress=False)
    merged = merge_shards([a, b], tmp_path / "m")
    assert [f.id for f in merged.frames] == list(range(5))
    assert [f.world for f in merged.frames] == ["a"] * 2 + ["b"] * 3
    meta = json.loads((tmp_path / "m" / "meta.json").read_text())
    assert meta["counts"] == {"frames": 5, "by_split": {"train": 5}, "by_world": {"a": 2, "b": 3}}
    assert meta["worlds"] == ["a", "b"]
    src_b = Dataset.open(b)
    for k in range(3):  # the merged frame is the shard's, bit for bit
        assert (merged.image(2 + k) == src_b.image(k)).all() and (merged.scan(2 + k) == src_b.scan(k)).all()
    assert merged.frames[3].pose == src_b.frames[1].pose
    r = CliRunner().invoke(cli, ["dataset", "report", str(tmp_path / "m"), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "m" / "report" / "report.json").read_text())["frames"] == 5


def test_cli_collect_with_workers(tmp_path, single):
    from floorline.worlds.schema import save_world

    paths = []
    for w in _worlds():
        paths.append(tmp_path / f"{w.name}.yaml")
        save_world(w, paths[-1])
    rig = tmp_path / "rig.yaml"
    small_rig().save(rig)
    out = tmp_path / "ds"
    r = CliRunner().invoke(cli, ["collect", *map(str, paths), "--rig", str(rig), "--frames-per-world", str(FPW),
                                 "--seed", "4", "--workers", "2", "--out", str(out), "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output[r.output.index('{"dataset"') :].splitlines()[0])
    assert summary["frames"] == 2 * FPW and "failed" not in summary
    got = Dataset.open(out)
    ref = Dataset.open(single)
    assert [(f.world, f.pose) for f in got.frames] == [(f.world, f.pose) for f in ref.frames]
    assert all((got.image(i) == ref.image(i)).all() for i in range(2 * FPW))

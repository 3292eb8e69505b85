"""Kill tests (issue 12 item 4): ``collect``, ``label``, ``train``, ``import-bag`` and ``export-bag``
killed with SIGKILL at a random point of their run (a seeded delay, uniform over the measured length
of an uninterrupted run, imports included). Afterwards the output is absent, complete, or resumable,
``dataset report`` says which, and finishing the job gives what the uninterrupted run gave.

Each run is a real subprocess (``python -m floorline.cli``), so no ``finally`` block runs after the
kill, just as with a power cut. One seed of ``collect`` runs by default; the rest are marked slow.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from robust_helpers import SMALL_RIG, TINY_WORLD

from floorline.worlds.schema import save_world, world_from_dict

SRC = Path(__file__).resolve().parents[2] / "src"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("PYOPENGL_PLATFORM", "osmesa")
    return env


def cli(*args: object, check: bool = True, timeout: float = 300) -> subprocess.CompletedProcess:
    res = subprocess.run(
        [sys.executable, "-m", "floorline.cli", *map(str, args)],
        env=_env(),
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check:
        assert res.returncode == 0, res.stderr
    return res


def timed(*args: object) -> float:
    t0 = time.monotonic()
    cli(*args)
    return time.monotonic() - t0


def kill_after(delay_s: float, *args: object) -> int:
    """Start the command, SIGKILL it after ``delay_s`` (if it is still running); its return code."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "floorline.cli", *map(str, args)],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        proc.wait(timeout=delay_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    return proc.returncode


def report_state(ds: Path) -> str:
    """What ``dataset report`` says: ``absent``, ``resumable`` or ``complete``."""
    res = cli("dataset", "report", ds, "--out", ds.parent / f"{ds.name}_report", "--json", check=False)
    if res.returncode == 0:
        return json.loads(res.stdout)["state"]["state"]
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    if "dataset folder not found" in res.stderr:
        return "absent"
    assert "resumable" in res.stderr, res.stderr  # a 0-frame dataset: the warning says so
    return "resumable"


def frames(ds: Path) -> list[dict]:
    return [json.loads(ln) for ln in (ds / "frames.jsonl").read_text().splitlines()]


def label_bytes(ds: Path) -> list[bytes]:
    return [p.read_bytes() for p in sorted((ds / "labels").glob("*.png"))]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("kill")
    world = root / "world.yaml"
    save_world(world_from_dict(TINY_WORLD), world)
    rig = root / "rig.yaml"
    rig.write_text(SMALL_RIG)
    return {"root": root, "world": world, "rig": rig}


def _collect_args(inputs, out: Path, n: int = 8) -> list[object]:
    return ["collect", inputs["world"], "--rig", inputs["rig"], "--frames-per-world", n, "--out", out]


def _check_collect(inputs, tmp_path: Path, seed: int) -> None:
    ref = tmp_path / "ref"
    t_full = timed(*_collect_args(inputs, ref))
    rng = np.random.default_rng(seed)
    out = tmp_path / "ds"
    kill_after(float(rng.uniform(0.2, 1.0)) * t_full, *_collect_args(inputs, out))
    state = report_state(out)
    assert state in ("absent", "resumable", "complete")
    if state == "absent":
        assert not out.exists()
        cli(*_collect_args(inputs, out))
    elif state == "resumable":
        cli(*_collect_args(inputs, out), "--resume")
    assert report_state(out) == "complete"
    # the resumed dataset is the uninterrupted one: same frames, poses, labels
    assert frames(out) == frames(ref)
    assert label_bytes(out) == label_bytes(ref)
    assert not list(out.rglob("*.tmp"))


def test_kill_collect_fast(inputs, tmp_path):
    _check_collect(inputs, tmp_path, seed=0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_kill_collect(inputs, tmp_path, seed):
    _check_collect(inputs, tmp_path, seed)


@pytest.fixture(scope="module")
def dataset(inputs) -> Path:
    ds = inputs["root"] / "ds"
    cli(*_collect_args(inputs, ds, n=12))
    return ds


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kill_label(dataset, tmp_path, seed):
    import shutil

    ref = tmp_path / "ref"
    shutil.copytree(dataset, ref)
    t_full = timed("label", ref, "--max-gap", "0", "--project-at", "lidar-height")
    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)
    rng = np.random.default_rng(seed)
    kill_after(
        float(rng.uniform(0.3, 1.0)) * t_full, "label", ds, "--max-gap", "0", "--project-at", "lidar-height"
    )
    state = report_state(ds)
    assert state in ("resumable", "complete")
    meta = json.loads((ds / "meta.json").read_text())
    if state == "resumable":
        assert "label_pending" in meta  # and train refuses it
        res = cli("train", ds, "--model", "fast", "--out", tmp_path / "run", check=False)
        assert res.returncode == 2 and "interrupted `floorline label`" in res.stderr
        cli("label", ds, "--max-gap", "0", "--project-at", "lidar-height")
    else:
        # complete: either untouched (killed before the journal) or fully relabelled
        assert meta["label"]["max_gap"] in (
            0,
            json.loads((dataset / "meta.json").read_text())["label"]["max_gap"],
        )
        if meta["label"]["max_gap"] != 0:
            assert label_bytes(ds) == label_bytes(dataset)
            cli("label", ds, "--max-gap", "0", "--project-at", "lidar-height")
    assert report_state(ds) == "complete"
    assert label_bytes(ds) == label_bytes(ref)
    assert not (ds / ".labels.pending").exists()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_kill_train(dataset, tmp_path, seed):
    args = ["train", dataset, "--model", "fast", "--width", "0.25", "--input-size", "64x48", "--epochs", "3",
            "--batch-size", "4", "--threads", "1", "--no-augment"]  # fmt: skip
    t_full = timed(*args, "--out", tmp_path / "ref")
    rng = np.random.default_rng(seed)
    out = tmp_path / "run"
    kill_after(float(rng.uniform(0.3, 1.0)) * t_full, *args, "--out", out)
    # absent / resumable (last.pt) / complete (metrics.json with every epoch); a fresh start otherwise
    if (out / "last.pt").exists():
        cli(*args, "--out", out, "--resume")
    else:
        cli(*args, "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    ref = json.loads((tmp_path / "ref" / "metrics.json").read_text())
    assert len(metrics["epochs"]) == len(ref["epochs"]) == 3
    assert [e["train_loss"] for e in metrics["epochs"]] == pytest.approx(
        [e["train_loss"] for e in ref["epochs"]], rel=1e-5
    )


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kill_import_and_export_bag(dataset, inputs, tmp_path, seed):
    rng = np.random.default_rng(seed)
    # export-bag: afterwards the bag is absent (a rerun works) or complete (it reads back)
    t_full = timed("export-bag", dataset, "--out", tmp_path / "ref_bag")
    bag = tmp_path / "bag"
    kill_after(float(rng.uniform(0.3, 1.0)) * t_full, "export-bag", dataset, "--out", bag)
    if not bag.exists():
        cli("export-bag", dataset, "--out", bag)
    assert (bag / "metadata.yaml").is_file()
    # import-bag: afterwards the dataset is absent (a rerun works) or complete
    imp_args = ["--image-topic", "/camera/image_raw", "--scan-topic", "/scan", "--rig", dataset / "rig.yaml",
                "--odom-topic", "/odom"]  # fmt: skip
    t_full = timed("import-bag", bag, "--out", tmp_path / "ref_imp", *imp_args)
    imp = tmp_path / "imp"
    kill_after(float(rng.uniform(0.3, 1.0)) * t_full, "import-bag", bag, "--out", imp, *imp_args)
    state = report_state(imp)
    assert state in ("absent", "complete")
    if state == "absent":
        cli("import-bag", bag, "--out", imp, *imp_args)
    assert report_state(imp) == "complete"
    assert frames(imp) == frames(tmp_path / "ref_imp")
    assert len(frames(imp)) == len(frames(dataset))

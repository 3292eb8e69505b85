"""Optional rerun recording: the no-rerun error, the null recorder, and (when installed) a real .rrd."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.io.recording import NullRecorder, Recorder, open_recorder


def _log_everything(rec: NullRecorder) -> None:
    rng = np.random.default_rng(0)
    for k in range(3):
        t = 0.1 * k
        rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        rec.log_frame(t, rgb, (rgb[..., 0] > 127).astype(np.uint8))
        rec.log_scan(t, (0.1 * k, 0.0, 0.2), np.array([1.0, np.inf, 2.0]), np.array([-0.5, 0.0, 0.5]))
        rec.log_occupancy(t, rng.random((20, 30)), (-1.0, -0.5, 0.0), 0.05)
        rec.log_path(t, "local", np.column_stack([np.linspace(0, 1, 5), np.zeros(5)]))
        rec.log_pose(t, (0.1 * k, 0.0, 0.2 * k))


def test_without_rerun_open_says_how_to_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rerun", None)  # makes `import rerun` raise ImportError
    with pytest.raises(InputError, match=r"install floorline\[rerun\]") as e:
        Recorder.open(tmp_path / "run.rrd")
    assert "--rerun" in str(e.value) and "run.rrd" in str(e.value)
    assert not (tmp_path / "run.rrd").exists()


def test_open_checks_the_path(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"must end in \.rrd"):
        Recorder.open(tmp_path / "run.mcap")
    with pytest.raises(InputError, match="does not exist"):
        Recorder.open(tmp_path / "missing" / "run.rrd")


def test_null_recorder_does_nothing(tmp_path: Path) -> None:
    rec = open_recorder(None)
    assert type(rec) is NullRecorder
    with rec:
        _log_everything(rec)
    assert list(tmp_path.iterdir()) == []


def test_recorder_writes_rrd(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    path = tmp_path / "run.rrd"
    rec = open_recorder(path)
    assert isinstance(rec, Recorder)
    _log_everything(rec)
    with pytest.raises(InputError, match="differ in length"):
        rec.log_scan(0.0, (0, 0, 0), np.ones(3), np.ones(2))
    rec.close()
    rec.close()  # idempotent
    assert path.is_file() and path.stat().st_size > 1000
    with pytest.raises(RuntimeError, match="closed"):
        rec.log_pose(1.0, (0, 0, 0))

"""Output checks, one-line write failures and strict JSON (issue 12 item 2, issue 10 item 10)."""

from __future__ import annotations

import errno
import json
import math
import os

import numpy as np
import pytest

from floorline.errors import InputError
from floorline.io.jsonsafe import dumps, sanitize
from floorline.io.outputs import (
    atomic_write_bytes,
    check_out_file,
    check_out_folder,
    staged_folder,
)


def test_sanitize_gives_strict_json():
    obj = {
        "a": float("inf"),
        "b": [np.float32("nan"), -math.inf, 1.5],
        "c": np.int64(3),
        "d": (np.bool_(True),),
    }
    text = dumps(obj)
    assert json.loads(text) == {"a": None, "b": [None, None, 1.5], "c": 3, "d": [True]}
    assert "Infinity" not in text and "NaN" not in text
    assert sanitize({"x": np.array([1.0, np.inf])}) == {"x": [1.0, None]}


def test_out_folder_checks(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        check_out_folder(f)
    with pytest.raises(InputError, match="is a file, not a folder"):
        check_out_folder(f / "sub" / "deeper")  # works as root too: no chmod involved
    assert check_out_folder(tmp_path / "new" / "run") == tmp_path / "new" / "run"
    assert not (tmp_path / "new").exists()  # the check creates nothing


def test_out_file_needs_force(tmp_path):
    f = tmp_path / "w.yaml"
    f.write_text("x")
    with pytest.raises(InputError, match="--force"):
        check_out_file(f)
    assert check_out_file(f, force=True) == f
    with pytest.raises(InputError, match="is a folder"):
        check_out_file(tmp_path)


def test_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch):
    def full(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "replace", full)
    target = tmp_path / "x.bin"
    with pytest.raises(InputError, match=r"x\.bin: cannot write \(No space left on device\)"):
        atomic_write_bytes(target, b"data")
    assert list(tmp_path.iterdir()) == []  # no temporary file left


def test_staged_folder_is_absent_or_complete(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), staged_folder(out) as stage:
        (stage / "a").write_text("1")
        raise RuntimeError("fail midway")
    assert list(tmp_path.iterdir()) == []
    with staged_folder(out) as stage:
        (stage / "a").write_text("1")
        assert not out.exists()
    assert (out / "a").read_text() == "1" and sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    with pytest.raises(InputError, match="not empty"), staged_folder(out):
        pass

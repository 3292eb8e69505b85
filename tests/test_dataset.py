"""On-disk dataset: atomic writes, crash + resume, reading back, errors (DESIGN §4.3)."""

from __future__ import annotations

import json
import os
from dataclasses import replace

import numpy as np
import pytest

from floorline import dataset as dsmod
from floorline.dataset import Dataset, DatasetWriter, Frame, FrameRecord
from floorline.errors import InputError
from floorline.rig import CameraMount, RigConfig

W, H = 64, 48


@pytest.fixture
def rig() -> RigConfig:
    cam = replace(CameraMount(), width=W, height=H, fx=40.0, fy=40.0, cx=31.5, cy=23.5)
    return RigConfig(camera=cam)


def make_frame(i: int, rig: RigConfig, gt: bool = True, split: str = "train") -> Frame:
    rng = np.random.default_rng(i)
    img = rng.integers(0, 256, size=(H, W, 3), dtype=np.uint8)
    label = rng.choice(np.array([0, 1, 255], dtype=np.uint8), size=(H, W))
    g = rng.integers(0, 2, size=(H, W), dtype=np.uint8) if gt else None
    scan = rng.uniform(0.1, 8.0, size=rig.lidar.n_beams).astype(np.float32)
    scan[::7] = np.inf
    return Frame(
        image=img,
        label=label,
        scan=scan,
        world=f"w{i % 2}",
        pose=(i * 0.5, -1.0, 0.1 * i),
        stamp=0.1 * i,
        split=split,
        gt=g,
    )


def write(path, rig, n, **kw):
    with DatasetWriter(path, rig, {"label": {"project_at": "contact"}, "seeds": {"collect": 3}}, **kw) as w:
        for i in range(n):
            w.add(make_frame(i, rig))
    return w


def test_round_trip(tmp_path, rig):
    write(tmp_path / "ds", rig, 3)
    ds = Dataset.open(tmp_path / "ds")
    assert len(ds) == 3
    assert ds.frames[1] == FrameRecord(id=1, stamp=0.1, world="w1", pose=(0.5, -1.0, 0.1), split="train")
    for i in range(3):
        f = make_frame(i, rig)
        np.testing.assert_array_equal(ds.image(i), f.image)
        np.testing.assert_array_equal(ds.label(i), f.label)
        np.testing.assert_array_equal(ds.gt(i), f.gt)
        np.testing.assert_array_equal(ds.scan(i), f.scan)
        assert ds.scan(i).dtype == np.float32
    assert ds.rig.camera.width == W and ds.rig.camera.height == H
    assert ds.meta["format_version"] == dsmod.FORMAT_VERSION
    assert ds.meta["counts"]["frames"] == 3
    assert ds.meta["counts"]["by_split"] == {"train": 3}
    assert ds.meta["worlds"] == ["w0", "w1"]
    assert ds.meta["seeds"] == {"collect": 3}
    assert ds.meta["label"] == {"project_at": "contact"}
    # The calibration beside the frames is the undistorted rig camera.
    from floorline.geometry.camera_info import read_camera_info

    cam = read_camera_info(tmp_path / "ds" / "camera.yaml")
    assert (cam.width, cam.height, cam.fx, cam.cx) == (W, H, 40.0, 31.5)
    assert not cam.has_distortion
    # No temp files are left behind.
    assert not list((tmp_path / "ds").rglob("*.tmp"))


def test_frame_without_gt(tmp_path, rig):
    with DatasetWriter(tmp_path / "ds", rig) as w:
        w.add(make_frame(0, rig, gt=False))
    ds = Dataset.open(tmp_path / "ds")
    assert ds.gt(0) is None


def test_crash_between_files_and_jsonl_then_resume(tmp_path, rig, monkeypatch):
    path = tmp_path / "ds"
    w = DatasetWriter(path, rig, {"label": {"project_at": "contact"}})
    w.add(make_frame(0, rig))
    w.add(make_frame(1, rig))

    def boom(line):
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(w, "_append_line", boom)
    with pytest.raises(KeyboardInterrupt):
        w.add(make_frame(2, rig))
    # Frame 2's files exist but its line does not: the dataset is a valid 2-frame dataset.
    assert (path / "images" / "000002.png").exists()
    w._jsonl.close()  # the process died: its file handle is gone, meta.json was never rewritten
    ds = Dataset.open(path)
    assert [f.id for f in ds.frames] == [0, 1]
    # meta.json lags (never closed): readers count lines, not meta.
    assert len(ds) == 2

    # Resume overwrites frame 2's files with the new frame 2.
    other = make_frame(7, rig)
    with DatasetWriter(path, rig, {"label": {"project_at": "contact"}}, resume=True) as w2:
        assert w2.next_id == 2
        w2.add(replace(other, gt=None))
        w2.add(make_frame(3, rig))
    ds = Dataset.open(path)
    assert [f.id for f in ds.frames] == [0, 1, 2, 3]
    np.testing.assert_array_equal(ds.image(2), other.image)
    # The stale gt of the crashed attempt must not be attributed to the new frame 2.
    assert ds.gt(2) is None
    assert not (path / "gt" / "000002.png").exists()
    assert ds.meta["counts"]["frames"] == 4


def test_partial_jsonl_line_is_ignored_and_truncated_on_resume(tmp_path, rig):
    path = tmp_path / "ds"
    write(path, rig, 2)
    with open(path / "frames.jsonl", "ab") as f:
        f.write(b'{"id": 2, "stamp": 0.2, "wor')  # crash in the middle of the append
    assert len(Dataset.open(path)) == 2
    with DatasetWriter(path, rig, resume=True) as w:
        w.add(make_frame(2, rig))
    lines = (path / "frames.jsonl").read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(s)["id"] == i for i, s in enumerate(lines))


def test_crash_inside_file_write_leaves_no_temp(tmp_path, rig, monkeypatch):
    path = tmp_path / "ds"
    w = DatasetWriter(path, rig)
    real = dsmod.os.replace
    calls = {"n": 0}

    def flaky_replace(src, dst):
        calls["n"] += 1
        if calls["n"] == 2:  # the label file of the first frame
            raise OSError("disk full")
        return real(src, dst)

    monkeypatch.setattr(dsmod.os, "replace", flaky_replace)
    # A full disk is one line naming the file (issue 12), not a raw OSError.
    with pytest.raises(InputError, match=r"labels/000000\.png: cannot write \(disk full\)"):
        w.add(make_frame(0, rig))
    assert not list(path.rglob("*.tmp"))
    w._jsonl.close()
    assert len(Dataset.open(path)) == 0


def test_existing_dataset_needs_resume(tmp_path, rig):
    write(tmp_path / "ds", rig, 1)
    with pytest.raises(InputError, match="--resume"):
        DatasetWriter(tmp_path / "ds", rig)


def test_resume_refuses_other_rig_or_label_settings(tmp_path, rig):
    write(tmp_path / "ds", rig, 1)
    other = replace(rig, camera=replace(rig.camera, height_m=0.5))
    with pytest.raises(InputError, match="rig"):
        DatasetWriter(tmp_path / "ds", other, resume=True)
    with pytest.raises(InputError, match="label"):
        DatasetWriter(tmp_path / "ds", rig, {"label": {"project_at": "lidar-height"}}, resume=True)


def test_add_refuses_wrong_sizes(tmp_path, rig):
    with DatasetWriter(tmp_path / "ds", rig) as w:
        f = make_frame(0, rig)
        with pytest.raises(InputError, match="image"):
            w.add(replace(f, image=f.image[:-1]))
        with pytest.raises(InputError, match="label"):
            w.add(replace(f, label=f.label.astype(np.int32)))
        with pytest.raises(InputError, match="split"):
            w.add(replace(f, split="dev"))
        with pytest.raises(InputError, match="pose"):
            w.add(replace(f, pose=(0.0, float("nan"), 0.0)))
        assert w.next_id == 0


def test_open_errors_name_the_file(tmp_path, rig):
    with pytest.raises(InputError, match="not found"):
        Dataset.open(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match=r"meta\.json"):
        Dataset.open(tmp_path / "empty")

    path = tmp_path / "ds"
    write(path, rig, 2)
    meta = path / "meta.json"
    good = meta.read_text()
    meta.write_text("{not json")
    with pytest.raises(InputError, match=r"meta\.json: not valid JSON"):
        Dataset.open(path)
    meta.write_text(good.replace('"format_version": 1', '"format_version": 99'))
    with pytest.raises(InputError, match="format_version"):
        Dataset.open(path)
    meta.write_text(good)

    jsonl = path / "frames.jsonl"
    lines = jsonl.read_text().splitlines()
    jsonl.write_text(lines[0] + "\nGARBAGE\n")
    with pytest.raises(InputError, match=r"frames\.jsonl: line 2"):
        Dataset.open(path)
    jsonl.write_text(lines[1] + "\n")
    with pytest.raises(InputError, match="ids"):
        Dataset.open(path)
    jsonl.write_text("\n".join(lines) + "\n")

    ds = Dataset.open(path)
    (path / "images" / "000001.png").write_bytes(b"\x89PNG broken")
    with pytest.raises(InputError, match=r"images/000001\.png: not a readable PNG"):
        ds.image(1)
    (path / "scans" / "000001.npy").write_bytes(b"junk")
    with pytest.raises(InputError, match=r"scans/000001\.npy"):
        ds.scan(1)
    (path / "labels" / "000000.png").unlink()
    with pytest.raises(InputError, match=r"labels/000000\.png: file missing"):
        ds.label(0)
    with pytest.raises(InputError, match="no frame with id 5"):
        ds.image(5)


def test_image_size_disagreeing_with_calibration_is_refused(tmp_path, rig):
    import cv2

    path = tmp_path / "ds"
    write(path, rig, 1)
    cv2.imwrite(str(path / "images" / "000000.png"), np.zeros((H + 2, W, 3), np.uint8))
    with pytest.raises(InputError, match=r"000000\.png: image is 64x50 but the calibration says 64x48"):
        Dataset.open(path).image(0)
    # A calibration that disagrees with rig.yaml is refused on open.
    from floorline.geometry.camera_info import write_camera_info

    write_camera_info(rig.camera.model().scaled(2 * W, 2 * H), path / "camera.yaml")
    with pytest.raises(InputError, match=r"camera\.yaml"):
        Dataset.open(path)


def test_relabel_rewrites_labels_and_meta(tmp_path, rig):
    pytest.importorskip("floorline.labeling")
    from floorline.labeling import LabelConfig, weak_label

    path = tmp_path / "ds"
    write(path, rig, 2)
    cfg = LabelConfig(project_at="lidar-height")
    assert dsmod.relabel(path, cfg) == 2
    ds = Dataset.open(path)
    for i in range(2):
        np.testing.assert_array_equal(ds.label(i), weak_label(ds.scan(i), rig, cfg))
    assert ds.meta["label"]["project_at"] == "lidar-height"
    assert not list(path.rglob("*.tmp"))


# --- issue 12: interrupted writers ------------------------------------------------------------


def _relabel_reference(tmp_path, rig, n):
    from floorline.dataset import relabel
    from floorline.labeling import LabelConfig

    ref = tmp_path / "ref"
    write(ref, rig, n)
    relabel(ref, LabelConfig(max_gap=0))
    return ref


@pytest.mark.parametrize("stop_at", range(1, 12))
def test_relabel_interrupted_at_every_replace_is_resumable(tmp_path, rig, monkeypatch, stop_at):
    """Interrupt relabel at its k-th os.replace: the dataset says resumable (never a silent mix of two
    settings), training refuses it, and rerunning gives exactly the uninterrupted labels."""
    from floorline.dataset import relabel
    from floorline.labeling import LabelConfig

    n = 4
    ref = _relabel_reference(tmp_path, rig, n)
    path = tmp_path / "ds"
    write(path, rig, n)
    real = os.replace
    calls = {"n": 0}

    def stop(src, dst):
        calls["n"] += 1
        if calls["n"] == stop_at:
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(os, "replace", stop)
    try:
        relabel(path, LabelConfig(max_gap=0))
        finished = True
    except KeyboardInterrupt:
        finished = False
    monkeypatch.setattr(os, "replace", real)
    ds = Dataset.open(path)
    if finished:  # fewer replaces than stop_at: ran to the end
        assert ds.state().state == "complete"
    elif stop_at == 1:  # before the journal entry in meta.json: nothing changed, still consistent
        assert ds.state().state == "complete" and ds.meta["label"] == {"project_at": "contact"}
        relabel(path, LabelConfig(max_gap=0))
    else:
        assert ds.state().state == "resumable" and "floorline label" in ds.state().line()
        with pytest.raises(InputError, match="label_pending"):
            ds.check_trainable()
        relabel(path, LabelConfig(max_gap=0))
    ds = Dataset.open(path)
    assert ds.state().state == "complete" and "label_pending" not in ds.meta
    for i in range(n):
        assert np.array_equal(ds.label(i), Dataset.open(ref).label(i))
    assert not (path / ".labels.pending").exists()


def test_truncated_last_line_and_stale_counts_are_reported(tmp_path, rig):
    path = tmp_path / "ds"
    write(path, rig, 3)
    jsonl = path / "frames.jsonl"
    data = jsonl.read_bytes()
    jsonl.write_bytes(data[:-20])  # a kill during the third line's append
    ds = Dataset.open(path)
    assert len(ds) == 2 and ds.meta["counts"]["frames"] == 2  # counts from the lines, not meta.json
    line = ds.state().line()
    assert "partial line" in line and "meta.json counts 3 frames, frames.jsonl holds 2" in line


def test_interrupted_collection_is_resumable(tmp_path, rig):
    path = tmp_path / "ds"
    with DatasetWriter(path, rig, {"collect": {"frames_per_world": 3, "worlds": ["a", "b"]}}) as w:
        for i in range(4):
            w.add(make_frame(i, rig))
    st = Dataset.open(path).state()
    assert st.state == "resumable" and "4 of 6 frames" in st.line() and "--resume" in st.line()


def test_label_pixel_value_names_the_file(tmp_path, rig):
    import cv2

    path = tmp_path / "ds"
    write(path, rig, 1)
    p = path / "labels" / "000000.png"
    m = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    m[3, 5] = 7
    cv2.imwrite(str(p), m)
    with pytest.raises(InputError, match=r"000000\.png: pixel \(5, 3\) has value 7"):
        Dataset.open(path).label(0)


def test_new_dataset_appears_whole_or_not_at_all(tmp_path, rig, monkeypatch):
    """A failure while the skeleton is written leaves no folder (a rerun is not refused)."""
    import floorline.dataset as dsmod_

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(dsmod_.DatasetWriter, "_write_camera_yaml", boom)
    with pytest.raises(KeyboardInterrupt):
        DatasetWriter(tmp_path / "ds", rig)
    assert not (tmp_path / "ds").exists() and list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    write(tmp_path / "ds", rig, 1)
    assert len(Dataset.open(tmp_path / "ds")) == 1

"""A corpus of bad inputs fed to the CLI (issue 12 item 3).

For every case: exit status 2, exactly one line on stderr that names the file, field or value, no
traceback, and the good inputs and any earlier output byte-for-byte untouched.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest
from robust_helpers import TINY_WORLD, run_cli, tree_digest

_PROGRESS = re.compile(r"^[\w-]+( [\w/-]+)*:\s+\d+%\|")
Case = Callable[[dict[str, Path], Path], tuple[list[object], str]]
CASES: dict[str, Case] = {}


def case(name: str) -> Callable[[Case], Case]:
    def deco(fn: Case) -> Case:
        assert name not in CASES
        CASES[name] = fn
        return fn

    return deco


def _write(p: Path, text: str | bytes) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def _world(d: Path, **changes) -> Path:
    import yaml

    data = json.loads(json.dumps(TINY_WORLD))
    data.update(changes)
    return _write(d / "world.yaml", yaml.safe_dump(data))


def _copy_ds(good, d: Path) -> Path:
    ds = d / "ds"
    shutil.copytree(good["ds"], ds)
    return ds


# --- worlds ---------------------------------------------------------------------------------
@case("world-binary")
def _(good, d):
    return ["world", "show", _write(d / "w.yaml", bytes(range(256)) * 4), "--out", d / "o.png"], "w.yaml"


@case("world-bad-yaml")
def _(good, d):
    return ["world", "show", _write(d / "w.yaml", "name: [oops\n"), "--out", d / "o.png"], "line 2"


@case("world-start-equals-goal")
def _(good, d):
    return ["plan", _world(d, goal=[0.8, 0.8]), "--max-time", "2"], "goal"


@case("world-start-in-wall")
def _(good, d):
    return ["plan", _world(d, start=[0.0, 0.0, 0]), "--max-time", "2"], "start"


@case("world-500m")
def _(good, d):
    big = {"segments": [[0, 0, 500, 0], [500, 0, 500, 500], [500, 500, 0, 500], [0, 500, 0, 0]]}
    return ["plan", _world(d, walls=big, goal=[498, 498]), "--max-time", "2"], "500"


@case("world-3-vertex-obj")
def _(good, d):
    _write(d / "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    obs = [{"shape": "mesh", "file": "tri.obj", "pose": [2, 2, 0]}]
    return ["world", "show", _world(d, obstacles=obs), "--out", d / "o.png"], "tri.obj"


@case("world-flat-obj")
def _(good, d):
    _write(d / "flat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    obs = [{"shape": "mesh", "file": "flat.obj", "pose": [2, 2, 0]}]
    return ["world", "show", _world(d, obstacles=obs), "--out", d / "o.png"], "coplanar"


@case("world-missing")
def _(good, d):
    return ["navigate", d / "nope.yaml", "--mode", "lidar"], "nope.yaml"


@case("world-unknown-key")
def _(good, d):
    return ["world", "show", _world(d, colour="red"), "--out", d / "o.png"], "colour"


# --- maps -----------------------------------------------------------------------------------
@case("map-bad-yaml")
def _(good, d):
    _write(d / "map.yaml", "image: [\n")
    return ["plan", _world(d, prior_map="map.yaml"), "--max-time", "2"], "map.yaml"


@case("map-missing-image")
def _(good, d):
    _write(d / "map.yaml", "image: none.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    return ["plan", _world(d, prior_map="map.yaml"), "--max-time", "2"], "none.pgm"


# --- rigs and calibrations --------------------------------------------------------------------
@case("rig-empty")
def _(good, d):
    return ["error-map", "--rig", _write(d / "rig.yaml", ""), "--out", d / "em"], "empty rig file"


@case("rig-bad-yaml")
def _(good, d):
    return ["error-map", "--rig", _write(d / "rig.yaml", "camera: [\n"), "--out", d / "em"], "line 2"


@case("rig-tilted-up")
def _(good, d):
    rig = _write(d / "rig.yaml", "camera:\n  tilt_deg: -30\n")
    return ["error-map", "--rig", rig, "--out", d / "em"], "camera.tilt_deg"


@case("rig-unknown-key")
def _(good, d):
    rig = _write(d / "rig.yaml", "camera:\n  zoom: 2\n")
    return ["collect", good["world"], "--rig", rig, "--out", d / "ds"], "zoom"


@case("rig-binary")
def _(good, d):
    rig = _write(d / "rig.yaml", b"\xff\xfe\x00\x81" * 64)
    return ["collect", good["world"], "--rig", rig, "--out", d / "ds"], "rig.yaml"


@case("camera-yaml-bad")
def _(good, d):
    _write(d / "cam.yaml", "image_width: [\n")
    rig = _write(d / "rig.yaml", "camera:\n  calibration: cam.yaml\n")
    return ["error-map", "--rig", rig, "--out", d / "em"], "cam.yaml"


@case("camera-yaml-missing-field")
def _(good, d):
    _write(d / "cam.yaml", "image_width: 640\n")
    rig = _write(d / "rig.yaml", "camera:\n  calibration: cam.yaml\n")
    return ["error-map", "--rig", rig, "--out", d / "em"], "cam.yaml"


# --- images and models -----------------------------------------------------------------------
@case("image-zero-byte")
def _(good, d):
    return ["segment", "classic", _write(d / "a.png", b""), "--out", d / "seg"], "a.png"


@case("image-text")
def _(good, d):
    return ["segment", "classic", _write(d / "a.png", "not a png"), "--out", d / "seg"], "a.png"


@case("image-folder-empty")
def _(good, d):
    (d / "imgs").mkdir()
    return ["segment", "classic", d / "imgs", "--out", d / "seg"], "imgs"


@case("model-garbage-pt")
def _(good, d):
    img = d / "a.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    return ["segment", _write(d / "m.pt", b"garbage"), img, "--out", d / "seg"], "m.pt"


@case("model-garbage-onnx")
def _(good, d):
    img = d / "a.png"
    cv2.imwrite(str(img), np.zeros((48, 64, 3), np.uint8))
    return ["segment", _write(d / "m.onnx", b"garbage"), img, "--out", d / "seg"], "m.onnx"


@case("model-unknown-arch")
def _(good, d):
    return ["export", "init:nope", "--out", d / "m.onnx"], "nope"


@case("export-huge-size")
def _(good, d):
    return ["export", "init:fast@0.25", "--out", d / "m.onnx", "--input-size", "100000x100000"], "100000"


@case("export-existing-out")
def _(good, d):
    out = _write(d / "m.onnx", b"earlier output")
    return ["export", "init:fast@0.25", "--out", out], "--force"


@case("export-not-onnx")
def _(good, d):
    return ["export", "init:fast@0.25", "--out", d / "m.bin"], "m.bin"


# --- datasets ---------------------------------------------------------------------------------
@case("dataset-missing")
def _(good, d):
    return ["dataset", "report", d / "none"], "none"


@case("dataset-no-meta")
def _(good, d):
    ds = _copy_ds(good, d)
    (ds / "meta.json").unlink()
    return ["dataset", "report", ds], "meta.json"


@case("dataset-bad-meta-json")
def _(good, d):
    ds = _copy_ds(good, d)
    (ds / "meta.json").write_text("{")
    return ["dataset", "report", ds], "meta.json"


@case("dataset-format-version")
def _(good, d):
    ds = _copy_ds(good, d)
    meta = json.loads((ds / "meta.json").read_text())
    meta["format_version"] = 99
    (ds / "meta.json").write_text(json.dumps(meta))
    return ["dataset", "report", ds], "format_version"


@case("dataset-corrupt-line")
def _(good, d):
    ds = _copy_ds(good, d)
    (ds / "frames.jsonl").write_text("{nope}\n")
    return ["dataset", "report", ds], "frames.jsonl"


@case("dataset-label-value-7")
def _(good, d):
    ds = _copy_ds(good, d)
    p = ds / "labels" / "000000.png"
    m = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    m[0, 0] = 7
    cv2.imwrite(str(p), m)
    return ["dataset", "report", ds], "000000.png"


@case("dataset-missing-image")
def _(good, d):
    ds = _copy_ds(good, d)
    (ds / "images" / "000001.png").unlink()
    return ["dataset", "report", ds], "000001.png"


@case("dataset-exists-collect")
def _(good, d):
    ds = _copy_ds(good, d)
    return ["collect", good["world"], "--rig", good["rig"], "--out", ds], "--resume"


@case("train-input-7x7")
def _(good, d):
    return ["train", good["ds"], "--model", "fast", "--input-size", "7x7", "--out", d / "run"], "7x7"


@case("train-unknown-model")
def _(good, d):
    return ["train", good["ds"], "--model", "resnet", "--out", d / "run"], "resnet"


# --- bags -------------------------------------------------------------------------------------
def _import(good, bag, d, *extra):
    return ["import-bag", bag, "--out", d / "imp", "--image-topic", "/camera/image_raw",
            "--scan-topic", "/scan", "--rig", good["rig"], *extra]  # fmt: skip


@case("bag-no-metadata")
def _(good, d):
    bag = d / "bag"
    shutil.copytree(good["bag"], bag)
    (bag / "metadata.yaml").unlink()
    return _import(good, bag, d), "metadata.yaml"


@case("bag-bad-metadata-yaml")
def _(good, d):
    bag = d / "bag"
    shutil.copytree(good["bag"], bag)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    return _import(good, bag, d), "metadata.yaml"


@case("bag-not-a-bag")
def _(good, d):
    return _import(good, _write(d / "x.bag", b"garbage"), d), "x.bag"


@case("bag-wrong-topic")
def _(good, d):
    args = _import(good, good["bag"], d)
    args[args.index("/camera/image_raw")] = "/nope"
    return args, "/nope"


@case("export-bag-existing")
def _(good, d):
    out = d / "out_bag"
    out.mkdir()
    _write(out / "keep.txt", "earlier output")
    return ["export-bag", good["ds"], "--out", out], "out_bag"


# --- options ----------------------------------------------------------------------------------
@case("navigate-seed-negative")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--seed", "-1"], "--seed"


@case("navigate-pose-noise-nan")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--pose-noise", "nan", "0", "0"], "nan"


@case("navigate-pose-noise-negative")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--pose-noise", "-1", "0", "0"], "--pose-noise"


@case("navigate-max-time-nan")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--max-time", "nan"], "--max-time"


@case("navigate-max-time-inf")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--max-time", "inf"], "inf"


@case("navigate-out-is-file")
def _(good, d):
    out = _write(d / "report", "earlier output")
    return ["navigate", good["world"], "--mode", "lidar", "--out", out], "report"


@case("navigate-out-under-file")
def _(good, d):
    f = _write(d / "afile", "x")
    return ["navigate", good["world"], "--mode", "lidar", "--out", f / "sub"], "afile"


@case("plan-out-is-file")
def _(good, d):
    return ["plan", good["world"], "--out", _write(d / "p", "earlier output")], "--out"


@case("bench-modes-repeated")
def _(good, d):
    return ["bench", "navigation", "--modes", "lidar,,lidar", "--episodes", "1"], "--modes"


@case("bench-modes-twice")
def _(good, d):
    return ["bench", "navigation", "--modes", "lidar,lidar", "--episodes", "1"], "lidar"


@case("bench-out-is-file")
def _(good, d):
    return ["bench", "navigation", "--episodes", "1", "--out", _write(d / "b", "x")], "--out"


@case("error-map-out-is-file")
def _(good, d):
    return ["error-map", "--out", _write(d / "em", "earlier output")], "em"


@case("world-generate-existing")
def _(good, d):
    out = _write(d / "w.yaml", "earlier output")
    return ["world", "generate", "--style", "office", "--seed", "1", "--out", out], "--force"


@case("collect-frames-zero")
def _(good, d):
    return ["collect", good["world"], "--frames-per-world", "0", "--out", d / "ds"], "--frames-per-world"


@case("collect-out-under-file")
def _(good, d):
    f = _write(d / "afile", "x")
    return ["collect", good["world"], "--out", f / "ds"], "afile"


@case("label-negative-gap")
def _(good, d):
    return ["label", good["ds"], "--max-gap", "-3"], "--max-gap"


@case("import-bag-tolerance-zero")
def _(good, d):
    return _import(good, good["bag"], d, "--tolerance", "0"), "--tolerance"


@case("navigate-faults-unknown-preset")
def _(good, d):
    return ["navigate", good["world"], "--mode", "lidar", "--faults", "meteor"], "meteor"


@case("navigate-faults-bad-probability")
def _(good, d):
    spec = _write(d / "f.yaml", "camera:\n  drop_prob: 1.5\n")
    return ["navigate", good["world"], "--mode", "lidar", "--faults", spec], "drop_prob"


@case("bench-styles-repeated")
def _(good, d):
    return ["bench", "navigation", "--styles", "office,,office", "--modes", "lidar"], "--styles"


@case("bench-styles-unknown")
def _(good, d):
    return ["bench", "navigation", "--styles", "office,castle", "--modes", "lidar"], "castle"


@case("bench-zero-shot-without-site")
def _(good, d):
    return ["bench", "navigation", "--modes", "zero-shot", "--episodes", "1"], "--protocol site"


@case("navigate-walled-off-goal")
def _(good, d):
    segs = [[0, 0, 8, 0], [8, 0, 8, 4], [8, 4, 0, 4], [0, 4, 0, 0], [4, 0, 4, 4]]
    w = _write(d / "walled.yaml", json.dumps({
        "name": "walled", "walls": {"height": 1.5, "thickness": 0.1, "texture": "plaster", "segments": segs},
        "floor": {"texture": "wood", "tile_m": 1.0}, "start": [1, 2, 0], "goal": [7, 2]}))  # fmt: skip
    return ["navigate", w, "--mode", "lidar"], "walled.yaml"


def test_corpus_is_large_enough():
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input(name, good, tmp_path):
    d = tmp_path / "case"
    d.mkdir()
    args, expect = CASES[name](good, d)
    before_good = tree_digest(good["root"])
    before_case = tree_digest(d)
    res = run_cli(args)
    # Progress bars (tqdm, redrawn with \r) are not messages: split them off and drop them.
    frags = re.split(r"[\r\n]", res.stderr)
    err_lines = [f.strip() for f in frags if f.strip() and not _PROGRESS.match(f.strip())]
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert "Traceback" not in res.output
    assert len(err_lines) == 1, err_lines
    assert err_lines[0].startswith("floorline: error: "), err_lines
    assert expect in err_lines[0], (expect, err_lines[0])
    assert tree_digest(good["root"]) == before_good  # the good inputs are untouched
    after_case = tree_digest(d)
    # every file there before (the bad input, any earlier output) is byte-for-byte the same
    assert {k: v for k, v in after_case.items() if k in before_case} == before_case

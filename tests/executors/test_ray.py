"""The Ray back end on a real Ray instance (``ray.init(num_cpus=2)``): the same rows and the same
dataset as the local executor, crashed tasks as failed rows, shards sent back without a shared disk."""

from __future__ import annotations

import os
from pathlib import Path

import exec_tasks
import pytest
from exec_tasks import small_rig, small_world, tree, without_timing

ray = pytest.importorskip("ray")

from floorline.bench.navigation import aggregate, episode_specs, failed_row, run_benchmark  # noqa: E402
from floorline.collect import collect  # noqa: E402
from floorline.executors import RayExecutor  # noqa: E402
from floorline.executors.sweep import run_sweep  # noqa: E402


@pytest.fixture(scope="module")
def ray_instance(tmp_path_factory):
    """A 2-CPU Ray instance whose workers import floorline and these helpers from this checkout."""
    import floorline

    crash_flag = tmp_path_factory.mktemp("ray") / "crash-now"
    paths = [str(Path(floorline.__file__).parents[1]), str(Path(__file__).parent)]
    env = {
        "PYTHONPATH": os.pathsep.join([*paths, os.environ.get("PYTHONPATH", "")]),
        "FLOORLINE_TEST_CRASH": str(crash_flag),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa"),
        "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "osmesa"),
    }
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": env}, log_to_driver=False)
    yield crash_flag
    ray.shutdown()


def test_bench_on_ray_gives_the_local_rows(ray_instance, tmp_path):
    local = run_benchmark(4, 0, ["lidar"], workers=1, max_time_s=4.0, progress=False)
    with RayExecutor() as ex:
        assert ex.parallelism == 2  # the instance of the test, reused and left running
        on_ray = run_benchmark(4, 0, ["lidar"], executor=ex, max_time_s=4.0, out_dir=tmp_path, progress=False)
    assert ray.is_initialized()
    assert without_timing(on_ray["rows"]) == without_timing(local["rows"])
    assert [r["index"] for r in on_ray["rows"]] == [0, 1, 2, 3]


def test_collect_on_ray_gives_the_local_dataset(ray_instance, tmp_path):
    worlds = [small_world("a"), small_world("b", start=(3.0, 0.6, 1.0))]
    kw = dict(frames_per_world=2, seed=3, progress=False)
    collect(worlds, small_rig(), tmp_path / "local", **kw)
    with RayExecutor() as ex:
        res = collect(worlds, small_rig(), tmp_path / "ray", executor=ex, **kw)
        assert res.failed == [] and res.frames == 4
        # a cluster without a shared disk: every shard comes back to the driver as an archive
        res = collect(worlds, small_rig(), tmp_path / "nodisk", executor=ex, shared_disk=False, **kw)
        assert res.failed == [] and res.frames == 4
    ref = tree(tmp_path / "local")
    assert tree(tmp_path / "ray") == ref
    assert tree(tmp_path / "nodisk") == ref


def test_killed_tasks_become_failed_rows_on_ray(ray_instance, tmp_path):
    with RayExecutor() as ex:
        out = {o.index: o for o in ex.map_unordered(exec_tasks.square_or_fail, [1, 2, 3, 7], progress=False)}
        assert out[0].result == 1 and out[3].result == 49
        assert out[1].failure.kind == "crashed"  # os._exit: the worker died, the sweep went on
        assert out[2].failure.kind == "error" and out[2].failure.reason == "ValueError: three is not allowed"

        specs = episode_specs(3, 0, ["blind"], None, 3.0, None)
        rows = run_sweep(specs, exec_tasks.episode_or_die, spec_key=lambda s: (s.mode, s.index),
                         row_key=lambda r: (r["mode"], r["index"]), failed_row=failed_row, executor=ex,
                         out_dir=tmp_path / "bench", progress=False)  # fmt: skip
        assert [r["index"] for r in rows] == [0, 1, 2]
        assert rows[1]["failure"] == "crashed" and rows[1]["error"]
        assert "error" not in rows[0] and "error" not in rows[2]
        assert aggregate(rows)["blind"]["episodes"] == 3

        # a world whose task dies: reported, the rest kept; resume on Ray finishes the dataset
        ray_instance.touch()
        worlds = [small_world("a"), small_world("bad", start=(3.0, 0.6, 1.0))]
        kw = dict(frames_per_world=2, seed=3, progress=False, simulator_factory=exec_tasks.crashing_simulator)
        res = collect(worlds, small_rig(), tmp_path / "ds", executor=ex, **kw)
        assert [f["world"] for f in res.failed] == ["bad"] and res.frames == 2
        ray_instance.unlink()
        res = collect(worlds, small_rig(), tmp_path / "ds", executor=ex, resume=True, **kw)
        assert res.failed == [] and res.frames == 4

"""``floorline bench planner --scene field``: the path-QP solver it drives with and reports."""

from __future__ import annotations

import json
from types import SimpleNamespace

from click.testing import CliRunner

from floorline.cli import cli


def _fake_run_world(seen: list):
    def run_world(world, rig, mode, *, perception=None, **kw):
        seen.append((mode, perception))
        cycle = SimpleNamespace(costmap_ms=1.0, replan_ms=0.0, plan_ms=2.0, rough_path_ms=0.5, bounds_ms=0.1,
                                qp_ms=0.4, total_ms=3.0, replanned=False, qp_iterations=7)  # fmt: skip
        return SimpleNamespace(
            cycles=[cycle, cycle], success=True, failure_cause=None, replans=0, recoveries=0
        )

    return run_world


def test_the_field_bench_drives_the_lidar_with_the_solver_it_names(monkeypatch) -> None:
    import floorline.navigation.episode as episode

    seen: list = []
    monkeypatch.setattr(episode, "run_world", _fake_run_world(seen))
    for flag, solver in (((), "osqp"), (("--qp-solver", "daqp"), "daqp")):
        seen.clear()
        res = CliRunner().invoke(
            cli, ["bench", "planner", "--scene", "field", "--worlds", "2", "--json", *flag]
        )
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        assert out["qp_solver"] == solver and out["cycles"] == 4
        # every episode ran in lidar mode with a sensor that asks for that solver (None: the default)
        assert [m for m, _ in seen] == ["lidar", "lidar"]
        assert all((p.qp_solver or "osqp") == solver for _, p in seen)


def test_the_field_bench_refuses_an_unknown_solver() -> None:
    res = CliRunner().invoke(cli, ["bench", "planner", "--scene", "field", "--qp-solver", "cvxpy"])
    assert res.exit_code == 2 and "--qp-solver" in res.output


def test_the_cli_offers_exactly_the_planners_solvers() -> None:
    """The CLI lists the solvers itself (it does not import the planner at start-up); keep them equal."""
    from floorline.commands.bench import planner
    from floorline.planning.local_planner import QP_SOLVERS

    option = next(p for p in planner.params if p.name == "qp_solver")
    assert tuple(option.type.choices) == QP_SOLVERS

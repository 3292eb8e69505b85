"""Progress checker and recovery behaviours against their definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from floorline.navigation.behaviors import (
    RECOVERY_ORDER,
    BackUp,
    ProgressChecker,
    ProgressConfig,
    RecoveryConfig,
    RecoverySequence,
    Spin,
    Wait,
)


def test_progress_checker_nav2_defaults() -> None:
    pc = ProgressChecker(ProgressConfig())
    pose = np.zeros(3)
    assert pc.check(pose, 0.0)
    assert pc.check(np.array([0.3, 0.0, 0.0]), 9.0)  # 0.3 m is not progress, but 9 s is within allowance
    assert not pc.check(np.array([0.3, 0.0, 0.0]), 10.01)
    assert pc.check(np.array([0.55, 0.0, 0.0]), 10.5)  # 0.55 m from the anchor: progress, new anchor
    assert pc.stalled_for(10.5) == 0.0
    assert not pc.check(np.array([0.6, 0.0, 0.0]), 20.6)


def test_recovery_sequence_order_exhaustion_and_reset() -> None:
    seq = RecoverySequence(RecoveryConfig(max_retries=6, reset_after_m=2.0))
    seq.note_pose(np.zeros(3))
    names = [seq.next_step() for _ in range(6)]
    assert names == [*RECOVERY_ORDER, *RECOVERY_ORDER[:2]]
    assert seq.exhausted
    seq.note_pose(np.array([1.0, 0.0, 0.0]))
    assert seq.exhausted  # 1 m is not enough progress
    seq.note_pose(np.array([2.1, 0.0, 0.0]))
    assert not seq.exhausted and seq.next_step() == "clear"
    assert seq.total == 7


def integrate(beh, pose, t, dt=0.05, limit=100.0):
    """Drive a unicycle with the behaviour's commands until it finishes; returns the trace."""
    trace = [(t, pose.copy())]
    beh.start(pose, t)
    while t < limit:
        cmd = beh.command(pose, t)
        if cmd is None:
            break
        v, w = cmd
        pose = pose + dt * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), w])
        pose[2] = math.atan2(math.sin(pose[2]), math.cos(pose[2]))
        t += dt
        trace.append((t, pose.copy()))
    return trace


def test_spin_turns_a_full_turn() -> None:
    cfg = RecoveryConfig(spin_rad=2 * math.pi, spin_rate_rps=1.0)
    trace = integrate(Spin(cfg), np.array([1.0, 2.0, 3.0]), 0.0)
    yaws = np.unwrap([p[2] for _, p in trace])
    assert yaws[-1] - yaws[0] == pytest.approx(2 * math.pi, abs=cfg.spin_rate_rps * 0.05 + 1e-3)
    assert np.allclose([p[:2] for _, p in trace], [1.0, 2.0])  # in place
    assert trace[-1][0] == pytest.approx(2 * math.pi / cfg.spin_rate_rps, abs=0.1)


def test_backup_drives_back_its_distance() -> None:
    cfg = RecoveryConfig(backup_m=0.3, backup_speed_mps=0.1)
    start = np.array([0.0, 0.0, 0.5])
    trace = integrate(BackUp(cfg), start, 0.0)
    end = trace[-1][1]
    back = -(end[:2] - start[:2]) @ np.array([math.cos(0.5), math.sin(0.5)])
    assert back == pytest.approx(0.3, abs=0.1 * 0.05 + 1e-6)
    assert end[2] == pytest.approx(0.5)


def test_wait_stands_still_for_its_time() -> None:
    trace = integrate(Wait(RecoveryConfig(wait_s=3.0)), np.zeros(3), 5.0)
    assert trace[-1][0] - 5.0 == pytest.approx(3.0, abs=0.051)
    assert np.allclose([p for _, p in trace], 0.0)


def test_behaviours_end_at_their_time_limit() -> None:
    cfg = RecoveryConfig(time_limit_s=1.0, spin_rate_rps=1e-3)
    trace = integrate(Spin(cfg), np.zeros(3), 0.0)
    assert trace[-1][0] == pytest.approx(1.0, abs=0.06)

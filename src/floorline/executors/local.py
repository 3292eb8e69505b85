"""The local back end: a pool of spawned worker processes that survives a worker's death.

``concurrent.futures.ProcessPoolExecutor`` marks the whole pool broken when one worker dies, and then
every pending task fails with it: one crashing episode would lose the sweep. Here each worker is a
long-lived spawned process with its own pipe, running one task at a time; the driver waits on the
pipes and the processes' sentinels together, so when a process dies it knows exactly which task it
was running. That task becomes a :class:`TaskFailure` (with the exit code or signal), a fresh worker
takes the dead one's place, and the rest of the sweep goes on.

Workers are spawned, not forked: each imports floorline afresh and builds its own MuJoCo model and GL
context (neither survives a fork), and they ignore SIGINT so that Ctrl-C stops the driver, which then
terminates them.
"""

from __future__ import annotations

import os
import signal
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from multiprocessing.connection import Connection, wait
from typing import Any

from floorline.errors import InputError
from floorline.executors import Executor, TaskFailure, TaskOutcome


def _failure_from_exception(exc: BaseException) -> TaskFailure:
    kind = "oom" if isinstance(exc, MemoryError) else "error"
    reason = f"{type(exc).__name__}: {exc}".strip().splitlines()[0][:300]
    return TaskFailure(kind, reason, traceback.format_exc())


def _worker_main(conn: Connection) -> None:
    """Loop of a worker process: receive ``(fn, spec)``, send back ``("ok", result)`` or a failure."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One task per core: BLAS/OpenMP pools sized to the machine would oversubscribe it.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return  # the driver went away
        if msg is None:
            return
        fn, spec = msg
        try:
            reply: tuple[Any, ...] = ("ok", fn(spec))
        except InputError as exc:
            reply = ("input", str(exc))
        except Exception as exc:  # a task's failure is data for its row, not the end of the worker
            reply = ("failed", _failure_from_exception(exc))
        try:
            conn.send(reply)
        except Exception as exc:  # e.g. a result that does not pickle
            conn.send(("failed", _failure_from_exception(exc)))


def _death_failure(exitcode: int | None) -> TaskFailure:
    """A failure for a task whose worker process ended without answering."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        hint = " (the kernel's out-of-memory killer sends SIGKILL)" if -exitcode == signal.SIGKILL else ""
        return TaskFailure("crashed", f"worker process killed by {name}{hint}")
    if exitcode is None:
        return TaskFailure("crashed", "worker process closed its pipe without a result")
    return TaskFailure("crashed", f"worker process exited with code {exitcode} without a result")


class _Worker:
    def __init__(self, ctx: Any) -> None:
        parent, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True, name="floorline-worker")
        self.proc.start()
        child.close()
        self.conn: Connection = parent
        self.task: tuple[int, Any] | None = None

    def stop(self, timeout: float = 5.0) -> None:
        if self.proc.is_alive() and self.task is None:
            try:
                self.conn.send(None)
            except (OSError, BrokenPipeError):  # the worker is already gone: nothing to tell it
                pass
            self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


class LocalExecutor(Executor):
    """``workers`` processes on this machine (``workers=1``: the tasks run in this process).

    Args:
        workers: how many tasks run at once (≥ 1).
    """

    name = "local"

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise InputError(f"must be at least 1, got {workers}", field="--workers")
        self.workers = int(workers)
        self.parallelism = self.workers
        self._pool: list[_Worker] = []
        self._ctx: Any = None

    def _run(self, fn: Callable[[Any], Any], specs: list[Any]) -> Iterator[TaskOutcome]:
        if self.workers == 1:
            yield from self._run_here(fn, specs)
        else:
            yield from self._run_pool(fn, specs)

    @staticmethod
    def _run_here(fn: Callable[[Any], Any], specs: list[Any]) -> Iterator[TaskOutcome]:
        for i, spec in enumerate(specs):
            try:
                result = fn(spec)
            except InputError:
                raise
            except Exception as exc:
                yield TaskOutcome(i, spec, failure=_failure_from_exception(exc))
                continue
            yield TaskOutcome(i, spec, result)

    def _spawn(self) -> _Worker:
        if self._ctx is None:
            import multiprocessing as mp

            self._ctx = mp.get_context("spawn")
        w = _Worker(self._ctx)
        self._pool.append(w)
        return w

    def _run_pool(self, fn: Callable[[Any], Any], specs: list[Any]) -> Iterator[TaskOutcome]:
        queue = deque(enumerate(specs))
        try:
            while True:
                # Replace workers that died while idle, then hand out work.
                for w in list(self._pool):
                    if w.task is None and not w.proc.is_alive():
                        self._pool.remove(w)
                        w.stop()
                idle = [w for w in self._pool if w.task is None]
                while queue and len(self._pool) < self.workers:
                    idle.append(self._spawn())
                for w in idle:
                    if not queue:
                        break
                    w.task = queue.popleft()
                    try:
                        w.conn.send((fn, w.task[1]))
                    except (OSError, BrokenPipeError):
                        pass  # the worker died: its sentinel reports the task below
                busy = [w for w in self._pool if w.task is not None]
                if not busy:
                    return
                ready = set(wait([w.conn for w in busy] + [w.proc.sentinel for w in busy]))
                for w in busy:
                    if w.conn not in ready and w.proc.sentinel not in ready:
                        continue
                    outcome = self._collect(w)
                    if outcome is not None:
                        yield outcome
        finally:
            # A generator closed early (an InputError, Ctrl-C): workers still busy hold stale tasks.
            for w in [w for w in self._pool if w.task is not None]:
                self._pool.remove(w)
                w.task = None
                w.proc.terminate()
                w.stop()

    def _collect(self, w: _Worker) -> TaskOutcome | None:
        assert w.task is not None
        index, spec = w.task
        msg = None
        try:
            if w.conn.poll():
                msg = w.conn.recv()
        except (EOFError, OSError):
            msg = None
        if msg is None:
            if w.proc.is_alive():
                w.proc.join(1.0)
                if w.proc.is_alive():
                    return None  # spurious wake-up: still working
            w.task = None
            self._pool.remove(w)
            code = w.proc.exitcode
            w.stop()
            return TaskOutcome(index, spec, failure=_death_failure(code))
        w.task = None
        status = msg[0]
        if status == "ok":
            return TaskOutcome(index, spec, msg[1])
        if status == "input":
            raise InputError(msg[1])
        return TaskOutcome(index, spec, failure=msg[1])

    def close(self) -> None:
        for w in self._pool:
            w.stop()
        self._pool.clear()

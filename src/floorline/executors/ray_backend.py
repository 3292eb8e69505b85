"""The Ray back end: one Ray task per spec, on a cluster or on a Ray instance started here.

Each task is ``fn(spec)`` as a Ray remote function with its CPU need declared (``num_cpus``), a name
that says what it runs (shown in the Ray dashboard and in ``ray list tasks``), and no automatic
retries (``max_retries=0``): a task that crashes, is killed by Ray's memory monitor or the kernel, or
loses its node becomes a :class:`TaskFailure` at once instead of running again and again. The worker
builds the world and the MuJoCo model inside the task from the spec; only specs and results travel.
Worker output goes to Ray's per-worker log files (``/tmp/ray/session_latest/logs``) and, prefixed with
the task's name, to the driver's terminal.

At most ``max_in_flight`` tasks are submitted at a time (by default twice the cluster's CPUs over the
task's CPUs), so a sweep of thousands of episodes does not fill the object store with results that
have not been read yet; the next task is submitted as each one is collected.

``pip install floorline[ray]`` installs Ray; without it this back end is an ``InputError``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

from floorline.errors import InputError
from floorline.executors import Executor, TaskFailure, TaskOutcome


def import_ray() -> Any:
    """The ``ray`` module, or an ``InputError`` saying how to install it."""
    try:
        import ray
    except ImportError as exc:
        raise InputError(
            "the ray executor needs Ray: pip install 'floorline[ray]' (or pip install ray)",
            field="--executor",
        ) from exc
    return ray


def _call(fn: Callable[[Any], Any], spec: Any) -> Any:
    """The body of every Ray task (module-level, so workers import it by name)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return fn(spec)


def _task_name(fn: Callable[[Any], Any], spec: Any, index: int) -> str:
    """``fn[label]`` for the dashboard: the spec's ``task_name``, else its mode/index/seed, else its position."""
    label = getattr(spec, "task_name", None)
    if label is None:
        parts = [str(getattr(spec, k)) for k in ("mode", "index", "seed") if hasattr(spec, k)]
        label = ":".join(parts) if parts else index
    return f"{fn.__name__}[{label}]"


class RayExecutor(Executor):
    """Runs tasks on Ray.

    Args:
        address: the cluster (``auto``, ``HOST:PORT``, ``ray://HOST:10001``); None starts a local Ray
            instance (or joins the one ``RAY_ADDRESS`` names). When Ray is already initialised in this
            process (a test, a notebook) that instance is used and left running.
        num_cpus_per_task: CPUs Ray reserves for each task.
        local_cpus: CPUs of a Ray instance started here (None: all of this machine's).
        max_in_flight: tasks submitted at once (None: 2 × cluster CPUs / ``num_cpus_per_task``).
    """

    name = "ray"

    def __init__(
        self,
        address: str | None = None,
        *,
        num_cpus_per_task: float = 1.0,
        local_cpus: int | None = None,
        max_in_flight: int | None = None,
    ) -> None:
        if not num_cpus_per_task > 0:
            raise InputError(f"must be > 0, got {num_cpus_per_task}", field="num_cpus_per_task")
        self._ray = ray = import_ray()
        self.num_cpus_per_task = float(num_cpus_per_task)
        self._owns = False
        if not ray.is_initialized():
            kw: dict[str, Any] = {"address": address, "log_to_driver": True}
            if address is None and not os.environ.get("RAY_ADDRESS"):
                kw["num_cpus"] = local_cpus
            try:
                ray.init(**kw)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise InputError(
                    f"cannot connect to Ray at {address or 'a new local instance'}: {exc}",
                    field="--ray-address",
                ) from exc
            self._owns = True
        cpus = float(ray.cluster_resources().get("CPU", 1.0))
        self.parallelism = max(1, int(cpus // self.num_cpus_per_task))
        self.max_in_flight = max_in_flight or 2 * self.parallelism
        self._remote = ray.remote(num_cpus=self.num_cpus_per_task, max_retries=0)(_call)

    def _failure(self, exc: BaseException) -> TaskFailure:
        ex = self._ray.exceptions
        text = str(exc).strip()
        first = text.splitlines()[0][:300] if text else type(exc).__name__
        if isinstance(exc, ex.RayTaskError):
            cause = exc.cause if exc.cause is not None else exc
            if isinstance(cause, InputError):
                raise InputError(str(cause)) from exc
            kind = "oom" if isinstance(cause, MemoryError) else "error"
            reason = f"{type(cause).__name__}: {cause}".strip().splitlines()[0][:300]
            return TaskFailure(kind, reason, text)
        if isinstance(exc, ex.OutOfMemoryError):
            return TaskFailure("oom", f"killed by Ray's memory monitor: {first}", text)
        if isinstance(exc, ex.NodeDiedError):
            return TaskFailure("crashed", f"node lost: {first}", text)
        return TaskFailure("crashed", f"{type(exc).__name__}: {first}", text)

    def _run(self, fn: Callable[[Any], Any], specs: list[Any]) -> Iterator[TaskOutcome]:
        ray = self._ray
        pending = list(enumerate(specs))
        pending.reverse()  # pop() from the end submits in spec order
        in_flight: dict[Any, tuple[int, Any]] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < self.max_in_flight:
                    i, spec = pending.pop()
                    ref = self._remote.options(name=_task_name(fn, spec, i)).remote(fn, spec)
                    in_flight[ref] = (i, spec)
                done, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in done:
                    i, spec = in_flight.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        yield TaskOutcome(i, spec, failure=self._failure(exc))
                        continue
                    yield TaskOutcome(i, spec, result)
        finally:
            for ref in in_flight:  # an early stop (InputError, Ctrl-C): do not leave tasks running
                ray.cancel(ref, force=True)

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False

"""Where the tasks of a sweep run: one interface, a local process pool or a Ray cluster.

A *task* is ``fn(spec)`` for one picklable ``spec`` (an episode, a world to collect in); ``fn`` is a
module-level function, imported by name in the worker, and builds everything heavy (the world, the
MuJoCo model, the network) itself, so nothing but the spec and the returned value cross processes.

:meth:`Executor.map_unordered` yields a :class:`TaskOutcome` per spec as tasks finish (not in spec
order; ``outcome.index`` is the spec's position, so callers sort to get the order of the specs back).
A task that raises, or whose process dies (a crash, ``os._exit``, the kernel's OOM killer, a lost
node), gives an outcome with a :class:`TaskFailure` instead of a result, and the other tasks go on.
An ``InputError`` raised by a task is the user's to fix, not a failure of that task: it stops the
sweep and is raised in the driver (the command line turns it into exit 2).

Back ends (:func:`make_executor`):

- ``local``: ``workers`` processes on this machine (spawned, each task in a long-lived worker process
  that keeps its caches, e.g. a loaded model); ``workers=1`` runs the tasks in this process, as the
  single-process commands always did (a hard crash then ends the command).
- ``ray``: one Ray task per spec with ``num_cpus`` declared, on the cluster at ``address`` (or a Ray
  instance started here); needs ``pip install floorline[ray]``.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from floorline.errors import InputError

EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class TaskFailure:
    """Why a task gave no result.

    Attributes:
        kind: ``error`` (the task raised), ``crashed`` (its process died or its node was lost) or
            ``oom`` (killed for memory).
        reason: one line for a table or a row.
        detail: the traceback or the back end's message, for logs.
    """

    kind: str
    reason: str
    detail: str = ""


@dataclass(frozen=True)
class TaskOutcome:
    """One finished task: the spec's position in the input, the spec, and its result or failure."""

    index: int
    spec: Any
    result: Any = None
    failure: TaskFailure | None = None

    @property
    def ok(self) -> bool:
        return self.failure is None


class Executor(abc.ABC):
    """Runs ``fn(spec)`` for many specs; subclasses implement :meth:`_run`.

    Use as a context manager (or call :meth:`close`) so worker processes and Ray connections that the
    executor started are released.
    """

    name = "base"
    #: how many tasks run at once (for progress messages and throughput figures)
    parallelism = 1

    def map_unordered(
        self,
        fn: Callable[[Any], Any],
        specs: Iterable[Any],
        *,
        progress: bool = True,
        desc: str = "tasks",
        unit: str = "task",
        initial: int = 0,
        total: int | None = None,
    ) -> Iterator[TaskOutcome]:
        """Yield one :class:`TaskOutcome` per spec as the tasks finish, with a tqdm bar on stderr.

        ``initial``/``total`` set the bar when some work was done before (a resumed sweep).
        """
        import sys

        from tqdm import tqdm

        specs = list(specs)
        bar = tqdm(
            total=total if total is not None else initial + len(specs),
            initial=initial,
            desc=desc,
            unit=unit,
            file=sys.stderr,
            disable=not progress,
        )
        failed = 0
        try:
            for outcome in self._run(fn, specs):
                if not outcome.ok:
                    failed += 1
                    bar.set_postfix(failed=failed)
                bar.update(1)
                yield outcome
        finally:
            bar.close()

    @abc.abstractmethod
    def _run(self, fn: Callable[[Any], Any], specs: list[Any]) -> Iterator[TaskOutcome]:
        """Yield one outcome per spec as its task finishes (the back end's own loop)."""

    def close(self) -> None:  # noqa: B027  (a no-op default: back ends without resources keep it)
        """Release what the executor started (idempotent)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_executor(
    name: str,
    *,
    workers: int = 1,
    ray_address: str | None = None,
    num_cpus_per_task: float = 1.0,
) -> Executor:
    """The executor called ``name`` (``local`` or ``ray``).

    Args:
        workers: processes of the local back end; for ``ray`` the number of CPUs of a Ray instance
            started here when no cluster is given (ignored when connecting to one).
        ray_address: Ray cluster to connect to (``auto``, ``HOST:PORT`` or ``ray://HOST:10001``); None
            starts a local instance unless ``RAY_ADDRESS`` is set or Ray is already initialised.
        num_cpus_per_task: CPUs Ray reserves for each task.
    """
    if name == "local":
        if ray_address is not None:
            raise InputError("only the ray executor connects to a cluster", field="--ray-address")
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(ray_address, num_cpus_per_task=num_cpus_per_task, local_cpus=workers)
    raise InputError(f"unknown executor {name!r} (valid: {', '.join(EXECUTORS)})", field="--executor")


def as_executor(executor: Executor | str, **kwargs: Any) -> tuple[Executor, bool]:
    """``executor`` itself, or a new one of that name; the flag says whether the caller must close it."""
    if isinstance(executor, Executor):
        return executor, False
    return make_executor(executor, **kwargs), True


# The back ends import the classes above; ray_backend imports Ray only when a RayExecutor is made.
from floorline.executors.local import LocalExecutor  # noqa: E402
from floorline.executors.ray_backend import RayExecutor  # noqa: E402

__all__ = [
    "EXECUTORS",
    "Executor",
    "LocalExecutor",
    "RayExecutor",
    "TaskFailure",
    "TaskOutcome",
    "as_executor",
    "make_executor",
]

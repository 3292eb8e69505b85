"""Kernels compiled on first use with numba, for the per-element loops of the hot paths.

numba is a dependency, but each kernel keeps a numpy reference beside it (tested bit for bit against
it), so a missing or broken numba degrades speed and never results. The kernels use strict IEEE
arithmetic (no ``fastmath``): LLVM may then neither fuse a multiply into an add nor reorder them,
which is what keeps their values equal to numpy's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

K = TypeVar("K")


def lazy_kernel(build: Callable[[Any], K]) -> Callable[[], K | None]:
    """A getter that returns ``build(numba)`` (built once, on the first call), or None without numba.

    ``build`` defines its kernels with ``numba.njit(cache=True)``, so a later process loads them from
    ``__pycache__`` instead of compiling again (about 0.5 s each)."""
    box: list[K | None] = []

    def get() -> K | None:
        if not box:
            try:
                import numba
            except ImportError:  # pragma: no cover - numba is a dependency
                box.append(None)
            else:
                box.append(build(numba))
        return box[0]

    return get

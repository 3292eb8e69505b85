"""Strict JSON for every file and ``--json`` line floorline writes (issue 10 item 10).

Python's ``json`` writes ``Infinity`` and ``NaN`` for non-finite floats, which no other JSON reader
accepts (``jq``, browsers, ``serde_json``). :func:`sanitize` turns them into ``null`` (the usual
"no value" of JSON, as pandas' ``to_json`` does) and numpy scalars and arrays into plain Python, so
:func:`dumps` can run ``json.dumps`` with ``allow_nan=False``: any non-finite value that slips
through is a loud error, never an invalid file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def sanitize(obj: Any) -> Any:
    """A copy of ``obj`` that strict JSON can hold: NaN/±inf → None, numpy → Python, tuples → lists.

    Mapping keys become strings (as ``json`` would), paths become strings.
    """
    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, int | np.integer) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Mapping):
        return {str(k): sanitize(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return [sanitize(v) for v in obj.tolist()]
    if isinstance(obj, list | tuple | set | frozenset):
        return [sanitize(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj  # json.dumps decides (a TypeError names an unsupported type)


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`sanitize` ``(obj)`` with ``allow_nan=False``."""
    kwargs.pop("allow_nan", None)
    return json.dumps(sanitize(obj), allow_nan=False, **kwargs)

"""One-line descriptions of YAML syntax errors (PyYAML's own messages take 4-7 lines)."""

from __future__ import annotations

from typing import Any


def yaml_problem(exc: Exception) -> str:
    """``"line L, column C: PROBLEM"`` for a ``yaml.YAMLError`` (1-based, as editors count)."""
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None)
    mark: Any = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    if problem is None:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        problem = lines[0] if lines else type(exc).__name__
    if mark is not None:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return str(problem)

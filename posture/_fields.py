"""Parameter fields with unit, allowed range and source, and their validation.

Identical copies live in ``posture``, ``glottis`` and ``tract`` so that each physics package
stands alone (none may import another); ``tests/test_layout.py`` checks the copies stay equal.
"""

from __future__ import annotations

import dataclasses
import math

from .errors import ParameterError


def param(default, unit: str, lo: float = -math.inf, hi: float = math.inf, source: str = ""):
    """A dataclass field carrying its unit, its allowed closed range [lo, hi] and its source."""
    return dataclasses.field(
        default=default, metadata={"unit": unit, "range": (lo, hi), "source": source}
    )


def validate(obj, where: str = "") -> None:
    """Raise ParameterError naming the field, value, unit and range of the first bad value."""
    prefix = f"{where}." if where else f"{type(obj).__name__}."
    for f in dataclasses.fields(obj):
        if "range" not in f.metadata:
            continue
        value = getattr(obj, f.name)
        lo, hi = f.metadata["range"]
        unit = f.metadata["unit"]
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{prefix}{f.name}={value!r} is not a number ({unit})") from None
        if not math.isfinite(x) or not lo <= x <= hi:
            raise ParameterError(
                f"{prefix}{f.name}={value!r} {unit} is outside the allowed range [{lo:g}, {hi:g}] {unit}"
            )


def describe(obj) -> list[dict]:
    """Rows of name, value, unit, range and source for every parameter field (for provenance)."""
    rows = []
    for f in dataclasses.fields(obj):
        if "unit" in f.metadata:
            rows.append(
                {
                    "name": f.name,
                    "value": getattr(obj, f.name),
                    "unit": f.metadata["unit"],
                    "range": list(f.metadata["range"]),
                    "source": f.metadata["source"],
                }
            )
    return rows

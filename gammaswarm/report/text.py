"""How the report writes numbers and tables in Markdown: parameter values, tick counts,
fractions, pipe tables. Used by every section of ``report.md`` (``markdown``, ``paired``,
``scorecard``)."""

from __future__ import annotations

import json
import math
from typing import Any, Sequence

import numpy as np
import pandas as pd

from ..analysis import rate_label

__all__ = ["table", "value", "ticks", "count", "frac"]


def _missing(v: Any) -> bool:
    try:
        return v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))
    except TypeError:
        return False


def value(v: Any) -> str:
    """A parameter value as text: rates as ``1/20000, 1/10000``, floats with 4 digits."""
    if _missing(v):
        return "–"
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, str) and v.startswith("["):
        try:
            return "[" + ", ".join(rate_label(float(r)) for r in json.loads(v)) + "]"
        except (ValueError, TypeError):
            return v
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def ticks(x: Any) -> str:
    """Ticks (or any large count) rounded to a whole number: ``1,234,568``."""
    if _missing(x):
        return "–"
    return f"{float(x):,.0f}"


count = ticks


def frac(x: Any, digits: int = 3) -> str:
    return "–" if _missing(x) else f"{float(x):.{digits}f}"


def table(headers: Sequence[str], rows: Sequence[Sequence[str]], align: Sequence[str] | None = None) -> str:
    """A Markdown pipe table; ``align`` per column: ``l`` or ``r``."""
    align = align or ["l"] * len(headers)
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    lines = ["| " + " | ".join(esc(h) for h in headers) + " |",
             "|" + "|".join(":---" if a == "l" else "---:" for a in align) + "|"]
    lines += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)

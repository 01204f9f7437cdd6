"""Strict JSON out of values that may hold non-finite floats: NaN and infinities become ``null``
in the object, before it is dumped (never by replacing text in the dumped JSON, which would
rewrite a scenario named "NaN field" or "Infinity loop" too).

Examples
--------
>>> strict_json({"name": "NaN Infinity", "regret": float("inf"), "rows": [float("nan"), 1.5]})
'{"name": "NaN Infinity", "regret": null, "rows": [null, 1.5]}'
"""

from __future__ import annotations

import json
import math
from typing import Any

__all__ = ["finite_or_null", "strict_json"]


def finite_or_null(obj: Any) -> Any:
    """``obj`` with every non-finite float (numpy's too) in it, at any depth of dicts, lists and
    tuples, replaced by ``None``; other values as they are."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_null(v) for v in obj]
    if type(obj).__module__ == "numpy" and hasattr(obj, "item"):  # a numpy scalar
        return finite_or_null(obj.item())
    return obj


def strict_json(obj: Any, **dumps: Any) -> str:
    """``json.dumps`` of ``obj`` as strict JSON (RFC 8259: no ``NaN``, ``Infinity``): non-finite
    floats as ``null``; an object JSON cannot hold is ``null`` too (``default``)."""
    dumps.setdefault("default", lambda o: None)
    return json.dumps(finite_or_null(obj), allow_nan=False, **dumps)

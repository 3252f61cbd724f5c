"""Several flights of one side of ``companion fidelity``: the median figure and the spread.

PX4 SIH draws its sensor noise afresh on every start and our SITL's noise follows its seed, so a
single flight of each gives a ratio that moves with the noise (over 3 seeds our z RMSE spanned
1.07–2.48× PX4's, and PX4's own z RMSE 24–54 cm). ``--seeds N`` flies each side N times; each
figure of a side is then the median over its flights (``median_metrics``) with its min–max span
(``spread``). The runs are not paired: PX4's noise has no seed to share.
"""

from __future__ import annotations

import statistics
from typing import Any

__all__ = ["median_metrics", "spread"]


def _leaves(d: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a.b.c": value}`` for every non-dict value of a nested dict."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_leaves(v, key + "."))
        else:
            out[key] = v
    return out


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _median(values: list) -> Any:
    """Median of the numbers (None when none is finite); a non-number is taken from the first run."""
    if not all(_number(v) or v is None for v in values):
        return values[0]
    nums = [v for v in values if v is not None and v == v]
    return statistics.median(nums) if nums else None


def median_metrics(runs: list[dict]) -> dict:
    """The figures of ``side_metrics`` for several flights: every number is the median over the
    flights (a figure missing in some flight is the median of the others); lists and text as the
    first flight's. One flight is returned unchanged."""
    if len(runs) == 1:
        return runs[0]
    flat = [_leaves(r) for r in runs]
    out: dict = {}
    for key in flat[0]:
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = _median([f.get(key) for f in flat])
    return out


def spread(runs: list[dict], keys: tuple[str, ...]) -> dict[str, list]:
    """``{"rmse.truth.x": [min, max], …}`` over the flights for each dotted key (None: no value)."""
    flat = [_leaves(r) for r in runs]
    out: dict[str, list] = {}
    for key in keys:
        nums = [f[key] for f in flat if _number(f.get(key)) and f[key] == f[key]]
        out[key] = [min(nums), max(nums)] if nums else [None, None]
    return out

"""``assert_same``: two results equal bit for bit, type for type, every key (issue 14's proofs)."""

from __future__ import annotations

import math


def assert_same(a, b, path: str = "") -> None:
    """Equal, bit for bit and type for type (NaN equal to NaN), every key of nested dicts, in order."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (path, list(a), list(b))
        for k in a:
            assert_same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), (path, a, b)
    else:
        assert type(a) is type(b) and a == b, (path, a, b)

"""Acceptance flights flown once per module over loopback UDP (``harness.acceptance``)."""

from __future__ import annotations

import pytest

from harness.acceptance import BOUNDS, FLIGHTS, analyse, check_bounds, fly, load_bounds


class Flown:
    """One flight's result JSON, recording and measured quantities, with the bounds to hold."""

    def __init__(self, name: str, workdir) -> None:
        assert BOUNDS.exists(), f"{BOUNDS} missing: run python -m harness.acceptance --measure"
        self.name = name
        self.flight = FLIGHTS[name]
        self.result, self.log = fly(self.flight, workdir)
        self.got = analyse(self.flight, self.result, self.log)
        self.bounds = load_bounds()

    def outside(self, *prefixes: str) -> list[str]:
        """Quantities whose name starts with one of ``prefixes`` that are outside their bounds."""
        b = self.bounds["flights"][self.name]
        sub = {"flights": {self.name: {k: {q: v for q, v in b[k].items() if q.startswith(prefixes)}
                                       for k in ("measured", "lower", "upper")}}}
        return check_bounds(self.name, self.got, sub)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    cache: dict[str, Flown] = {}

    def get(name: str) -> Flown:
        if name not in cache:
            cache[name] = Flown(name, tmp_path_factory.mktemp(name))
        return cache[name]
    return get

"""The mutation check's table stays live: every mutant's old text occurs exactly once in the tree,
its tests exist, and the runner reports a missing text as an error and a failing test as caught."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from harness.mutants import ROOT, Mutant, load_mutants, occurrences, run_mutant

MUTANTS = load_mutants()
REQUIRED = {"hgdo-estimate-zeroed", "observer-gain-sign", "dlambda-term-sign", "nn-adaptation-sign",
            "mixer-roll-sign", "ned-enu-swapped", "plant-disturbance-off", "motor-lag-off",
            "replay-check-one-setpoint", "offboard-watchdog-off", "signing-check-off",
            "truth-metric-reads-estimate", "observer-eps-changed", "wind-off", "motor-time-constants-swapped",
            "no-battery-sag", "rate-loop-d-term-flipped"}


def test_table_has_the_required_mutants():
    assert len(MUTANTS) >= 15
    assert REQUIRED <= {m.name for m in MUTANTS}


@pytest.mark.parametrize("m", MUTANTS, ids=lambda m: m.name)
def test_old_text_occurs_exactly_once(m):
    assert occurrences(ROOT, m) == 1, f"{m.name}: retarget {m.file} in harness/data/mutants.toml"


@pytest.mark.parametrize("m", MUTANTS, ids=lambda m: m.name)
def test_declared_tests_exist(m):
    for node in m.tests + m.system:
        path, _, name = node.partition("::")
        assert (ROOT / path).is_file(), f"{m.name}: no test file {path}"
        if name:
            base = re.sub(r"\[.*\]$", "", name.split("::")[-1])
            assert f"def {base}(" in (ROOT / path).read_text(), f"{m.name}: no test {name} in {path}"
    assert m.system, f"{m.name}: no system tests declared"


def _tiny_tree(tmp_path: Path) -> Path:
    (tmp_path / "mod.py").write_text("def f():\n    return 1\n")
    (tmp_path / "test_mod.py").write_text("from mod import f\n\n\ndef test_f():\n    assert f() == 1\n")
    return tmp_path


def test_runner_catches_a_failing_mutant_and_restores_the_file(tmp_path):
    tree = _tiny_tree(tmp_path)
    o = run_mutant(tree, Mutant("m", "mod.py", "return 1", "return 2", ("test_mod.py",), ()), "unit", 60)
    assert o.status == "caught" and o.caught
    assert "return 1" in (tree / "mod.py").read_text()
    o = run_mutant(tree, Mutant("s", "mod.py", "return 1", "return 1 + 0", ("test_mod.py",), ()), "unit", 60)
    assert o.status == "survived" and not o.caught


def test_runner_reports_a_missing_or_repeated_old_text_as_an_error(tmp_path):
    tree = _tiny_tree(tmp_path)
    o = run_mutant(tree, Mutant("gone", "mod.py", "return 3", "return 2", ("test_mod.py",), ()), "unit", 60)
    assert o.status == "error" and "0 times" in o.detail
    (tree / "mod.py").write_text("def f():\n    return 1\n\n\ndef g():\n    return 1\n")
    o = run_mutant(tree, Mutant("twice", "mod.py", "return 1", "return 2", ("test_mod.py",), ()), "unit", 60)
    assert o.status == "error" and "2 times" in o.detail

"""No function in companion/, sitl/ or mavlink_defs/ is over 60 lines, generated code aside (issue 12, item 1).

A function's length is its ``def`` line to its last line, docstring and blank lines included.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MAX_LINES = 60
# Functions allowed over the limit (none today); each entry must still be over, so the list only shrinks.
KNOWN_LONG: set[str] = set()


def _functions(tree: ast.AST, prefix: str = ""):
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield f"{prefix}{node.name}", node
            yield from _functions(node, f"{prefix}{node.name}.")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, f"{prefix}{node.name}.")


def function_lengths(root: Path = ROOT) -> dict[str, int]:
    """``file::qualified.name`` → lines, for every function in the three packages."""
    out = {}
    for pkg in ("companion", "sitl", "mavlink_defs"):
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel.startswith("mavlink_defs/generated/"):
                continue
            for name, node in _functions(ast.parse(f.read_text(), rel)):
                out[f"{rel}::{name}"] = node.end_lineno - node.lineno + 1
    return out


def test_no_function_over_60_lines():
    lengths = function_lengths()
    long = {k: n for k, n in lengths.items() if n > MAX_LINES and k not in KNOWN_LONG}
    assert not long, f"functions over {MAX_LINES} lines: " + ", ".join(f"{k} ({n})" for k, n in sorted(long.items()))


def test_known_long_functions_are_still_long_or_get_off_the_list():
    lengths = function_lengths()
    stale = [k for k in KNOWN_LONG if lengths.get(k, 0) <= MAX_LINES]
    assert not stale, f"now within {MAX_LINES} lines (or gone): remove from KNOWN_LONG: {stale}"

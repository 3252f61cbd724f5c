"""Time units are converted in one place: mavlink_defs.timebase (issue 12, contracts named once).

A heuristic, as the gravity and topic contracts are. A line is flagged when a time-conversion factor
(1e6, 1e-6, 1e3, 1e-3, 1e9, 1e-9, 1000, 1_000_000, 1_000_000_000 in any spelling) is an operand of
``*``, ``/``, ``//``, ``%`` or ``divmod`` and the term around it (the product or quotient, up to a
``,``, ``+``, ``-``, comparison, ``=``, ``:`` or an enclosing bracket) names a time: ``…_us``/``_ms``/
``_ns``/``_s``, ``t``, ``t_…``, ``dt``, ``time``, ``wall``, ``hz``, ``rate``, ``median``…
Other units (mm → m, mV, the PWM µs range, 1e-7 degrees) and tolerances (``t + 1e-9``,
``max(x, 1e-9)``) are not flagged. Write ``timebase.s_from_us(t_us)``, or in per-step code
``t_us * timebase.S_PER_US``. On the tree before this contract it flagged 60 of the raw conversions;
``best / n * 1e6`` (no time in the term) is the kind it cannot see.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ALLOWED = {"mavlink_defs/timebase.py": "the one module that converts"}
# Files another session owned while this contract landed; each still holds raw time conversions.
PENDING: dict[str, str] = {}

_LIT = r"(?<![\w.])(?:1(?:\.0*)?[eE][+-]?0*[369]|1_?000(?:_?000){0,2}(?:\.0*)?|0\.001|0\.000_?001)(?![\w.])"
_OP = r"(?:(?<!\*)\*(?!\*)|//?|%)"
_CONVERSION = re.compile(rf"{_OP}\s*{_LIT}|{_LIT}\s*{_OP}|divmod\([^()]*,\s*{_LIT}\s*\)")
_TIME_NAME = re.compile(r"(?i)(?<![a-z0-9])(?:us|ms|ns|usec|nsec|hz)(?![a-z0-9])|_s(?![a-z0-9])|\bt\b|\bt_|\bt\d"
                        r"|\bdt\b|time|wall|clock|rate|period|interval|delay|timeout|elapsed|sleep|median|\bmed\b"
                        r"|p99|stamp|\bsim")
_TERM_END = ",+-<>=:"


def _term(code: str, a: int, b: int) -> str:
    """The term of ``code`` around ``code[a:b]``: out to a ``_TERM_END`` or an unbalanced bracket."""
    i, depth = a, 0
    while i > 0 and not (depth == 0 and (code[i - 1] in _TERM_END or code[i - 1] in "([{")):
        depth += (code[i - 1] in ")]}") - (code[i - 1] in "([{")
        i -= 1
    j, depth = b, 0
    while j < len(code) and not (depth == 0 and (code[j] in _TERM_END or code[j] in ")]}")):
        depth += (code[j] in "([{") - (code[j] in ")]}")
        j += 1
    return code[i:j]


def _converts_time(code: str) -> bool:
    return any(_TIME_NAME.search(_term(code, m.start(), m.end())) for m in _CONVERSION.finditer(code))


def raw_time_conversions(root: Path = ROOT) -> list[str]:
    """``file:line: text`` of every line in the four packages that converts a time unit by a raw literal."""
    hits = []
    for pkg in ("companion", "sitl", "mavlink_defs", "harness"):
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel in ALLOWED or rel in PENDING or rel.startswith("mavlink_defs/generated/"):
                continue
            for i, line in enumerate(f.read_text().splitlines(), 1):
                code = line.split("#", 1)[0]
                if _converts_time(code):
                    hits.append(f"{rel}:{i}: {line.strip()}")
    return hits


def test_no_raw_time_conversion_outside_timebase():
    hits = raw_time_conversions()
    assert not hits, "raw time conversion outside mavlink_defs/timebase.py (use its helpers or factors):\n" + \
        "\n".join(hits)


def test_the_heuristic_flags_conversions_and_passes_other_units():
    flagged = ["t = t_us * 1e-6", "t_ns / 1e9", "(self.t_us // 1000) & 0xFFFFFFFF", "round(s.state.t * 1e6)",
               '"median_us": med * 1e6', "1e6 / rate_hz", "sec, nsec = divmod(t_ns, 1_000_000_000)",
               "int(msg.time_boot_ms) * 1000", "dt_us = v.dt * 1.0e6", '"step_wall_us": fly_wall / max(1, n) * 1e6',
               "last_t < sim_s * 1e6", "lag = gap_us * 1e-6"]
    passed = ["int((HOME_ALT_M - e.p_ned[2]) * 1000)", "cell_mv = int(v / cells * 1000)", 'r["alt"] * 1e-3',
              "t + 1e-9", "self.t_fc / max(1e-9, time.monotonic() - w)", "1000 + int(round(1000.0 * (value - lo)))",
              "t_us * timebase.S_PER_US", "np.array([0.01 * np.sin(t)]) + 1e-3 * rng.random(3)", "pwm_min_us: int = field(1000, range=(500, 2500))", "T ** 3"]
    assert [s for s in flagged if not _converts_time(s)] == []
    assert [s for s in passed if _converts_time(s)] == []

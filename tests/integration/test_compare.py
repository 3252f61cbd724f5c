"""``companion compare``: every controller flown, the paper's values verbatim beside ours, a report."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from companion.compare import AS_PRINTED_ROW, CONTROLLERS, EPS_SWEEP, PAPER_TABLE3_PRINTED

pytestmark = pytest.mark.integration


def test_compare_paper_short(tmp_path):
    out, js = tmp_path / "cmp", tmp_path / "cmp.json"
    p = subprocess.run([sys.executable, "-m", "companion", "compare", "--scenario", "paper", "--duration", "2",
                        "--out", str(out), "--json", str(js)], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    text = p.stdout
    for _, label, _, rf, nf, hg in PAPER_TABLE3_PRINTED:          # verbatim, as printed
        assert label in text
        for v in (rf, nf, hg):
            assert f"{v:.4f}" in text
    r = json.loads(js.read_text())["per_mode"][0]
    assert set(r["controllers"]) == {*CONTROLLERS, AS_PRINTED_ROW}
    assert all(c["completed"] for c in r["controllers"].values() if c["tuning"] == "tuned")
    assert [e["eps"] for e in r["eps_sweep"]] == list(EPS_SWEEP)
    # a slower observer tracks the disturbance worse (Fig. 2's point)
    d1 = [e["d1_rmse"] for e in r["eps_sweep"]]
    assert d1 == sorted(d1) and d1[0] < d1[-1] / 5
    md = (out / "report.md").read_text()
    assert "Declared assumptions" in md and "differ from the paper" in md and "v1 =" in md
    for f in ("fig2_hgdo_eps_sweep.png", "fig4_position_compare.png", "fig6_path_compare.png"):
        assert (out / f).stat().st_size > 10_000

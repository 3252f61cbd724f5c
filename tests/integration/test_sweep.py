"""``companion sweep``: a 20-draw campaign on both engines gives byte-identical per-run results."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration

ARGS = ["--scenario", "delivery", "--runs", "20", "--mode", "attitude", "--duration", "2", "--seed", "7"]


def _sweep(tmp_path, engine):
    out = tmp_path / f"{engine}.json"
    p = subprocess.run([sys.executable, "-m", "companion", "sweep", *ARGS, "--engine", engine, "--json", str(out)],
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(out.read_text()), p.stdout


@pytest.mark.interop
def test_sweep_local_and_ray_give_identical_runs(tmp_path):
    local, text = _sweep(tmp_path, "local")
    ray, _ = _sweep(tmp_path, "ray")
    assert len(local["runs"]) == 60
    assert json.dumps(local["runs"], sort_keys=True) == json.dumps(ray["runs"], sort_keys=True)
    # every controller flew the same 20 draws, and the draws differ from each other
    for c in ("hgdo-nn-afsmc", "rfbl", "nftsmc"):
        draws = [r["draw"] for r in local["runs"] if r["controller"] == c]
        assert len(draws) == 20 and len({d["noise_seed"] for d in draws}) == 20
        assert all(0.8 <= d["mass"] <= 1.2 for d in draws)
        s = local["summary"][c]
        assert s["runs"] == 20 and s["crashed"] == 0 and s["fly_away"] == 0
        assert s["spiral_rmse_m"]["worst"] < 0.5
        assert sum(m for _, m in local["yaw_load"][c]) == 20 and sum(n for n, _ in local["yaw_load"][c]) == 0
    assert "median" in text and "post-release yaw load" in text and local["timing"]["engine"] == "local" and ray["timing"]["engine"] == "ray"

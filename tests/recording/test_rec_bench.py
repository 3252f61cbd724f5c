"""The benchmark command runs and reports its numbers (no timing asserted: shared machines)."""

from __future__ import annotations

from mavlink_defs.recording.bench import bench_recorder


def test_bench_recorder_runs():
    out = bench_recorder(duration_s=0.2, repeats=1, verbose=False)
    # 0.2 s of the mix: 170 telemetry frames ×2, 50 commands ×2, 50 internals, 10 /tf
    assert out["messages"] == 2 * 170 + 2 * 50 + 50 + 10
    assert out["msgs_per_s"] > 0 and out["bytes"] > 0

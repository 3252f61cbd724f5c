"""Killing a launcher kills what it started (issue 14 item 8): ``companion sweep`` and its pool
workers, ``python -m harness.soak`` and ``companion fuzz`` and the companion and SITL they start.

Each test starts the launcher by its command line, waits (bounded) until its children exist,
records every descendant (walking /proc's ppid links) *before* the signal, signals the top
process only, and asserts that every recorded process ends within ``GONE_S``. SIGTERM and
SIGINT must also give exit code 128 + the signal, a one-line message and no traceback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from harness.checkpoint import Checkpoint
from tests.integration.procs import assert_all_gone, cmdline, descendants, maps, stderr_text, wait_until

pytestmark = pytest.mark.integration

GONE_S = 10.0             # wall s for every descendant to end once the top process is signalled
START_S = 120.0           # wall s for the children to appear (a loaded machine, cold imports)
# long flights, so that an orphaned campaign or flight would certainly outlive GONE_S; a campaign
# that dies with its top process is over in about a second whatever the flight length
SWEEP = ["-m", "companion", "sweep", "--runs", "2", "--duration", "30", "--workers", "2", "--controllers", "rfbl"]
SOAK = ["-m", "harness.soak", "--sim-s", "60", "--flood", "0", "--oversize", "0", "--param-storm", "0",
        "--gcs-odometry", "0"]
FUZZ = ["-m", "companion", "fuzz", "--frames", "1000", "--duration", "30"]
FIDELITY = ["-m", "companion", "fidelity", "--seeds", "1"]


def _start(tmp_path, args: list[str]) -> subprocess.Popen:
    """The launcher, its output to files (a pipe held open by an orphan would hang a reader)."""
    out, err = (open(tmp_path / name, "wb") for name in ("stdout", "stderr"))   # noqa: SIM115
    with out, err:
        return subprocess.Popen([sys.executable, *args], stdin=subprocess.DEVNULL, stdout=out, stderr=err)


def _children_up(top: subprocess.Popen, needles: list[str]) -> dict[int, str]:
    """All descendants of ``top`` once, for each needle, one has it in its command line (bounded)."""
    def ready():
        assert top.poll() is None, f"the launcher exited early ({top.returncode})"
        kids = descendants(top.pid)
        cmds = [cmdline(p) for p in kids]
        return kids if all(sum(n in c for c in cmds) >= needles.count(n) for n in needles) else None
    return wait_until(ready, START_S, f"{needles} among the descendants of {top.args[1:4]}")


def _sweep_flying(tmp_path, *extra: str) -> tuple[subprocess.Popen, dict[int, str]]:
    """The campaign once both pool workers are flying (they map numba's llvmlite: the flight's plant
    kernels, loaded by the first run after the worker's initializer), and its descendants."""
    top = _start(tmp_path, [*SWEEP, *extra])

    def flying():
        kids = _children_up(top, ["spawn_main", "spawn_main"])
        workers = [p for p in kids if "spawn_main" in cmdline(p)]
        return kids if sum(maps(p, "llvmlite") for p in workers) >= 2 else None
    wait_until(flying, START_S, "both pool workers flying (llvmlite mapped)")
    return top, descendants(top.pid)


def _signal(top: subprocess.Popen, kids: dict[int, str], sig: int) -> int:
    os.kill(top.pid, sig)
    try:
        code = top.wait(timeout=60)
    finally:
        top.kill()
    assert_all_gone(kids, GONE_S, f"{signal.Signals(sig).name} of {' '.join(top.args[1:4])}")
    return code


def _stderr_lines(tmp_path) -> list[str]:
    return (tmp_path / "stderr").read_text(errors="replace").strip().splitlines()


def _one_line_stop(tmp_path, code: int, sig: int, message: str) -> None:
    err = _stderr_lines(tmp_path)
    assert code == 128 + sig, (code, err[-5:])
    assert not any("Traceback" in ln or "Warning" in ln for ln in err), "\n".join(err[-20:])
    assert err[-1] == message, err[-5:]


def test_sigkilled_sweep_leaves_no_pool_worker(tmp_path):
    top, kids = _sweep_flying(tmp_path)
    assert _signal(top, kids, signal.SIGKILL) == -signal.SIGKILL


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_stopped_sweep_stops_its_workers_and_says_so_in_one_line(tmp_path, sig):
    ck = tmp_path / "ck.jsonl"
    top, kids = _sweep_flying(tmp_path, "--checkpoint", str(ck))
    code = _signal(top, kids, sig)
    _one_line_stop(tmp_path, code, sig, f"companion sweep: stopped by {signal.Signals(sig).name}; "
                                        f"{ck} holds the finished runs, the same command resumes")
    assert Checkpoint(ck).skipped_lines == 0


def test_checkpointed_sweep_sigkilled_mid_campaign_keeps_its_finished_runs(tmp_path):
    # GIVEN a one-worker campaign of 4 runs WHEN it is SIGKILLed once the first run is on the disk
    # THEN nothing it started survives, and the checkpoint holds whole records a resumed campaign reuses
    ck = tmp_path / "ck.jsonl"
    args = ["-m", "companion", "sweep", "--duration", "5", "--workers", "1", "--controllers", "rfbl",
            "--checkpoint", str(ck)]
    top = _start(tmp_path, [*args, "--runs", "4"])
    wait_until(lambda: ck.exists() and ck.read_bytes().count(b"\n") >= 1, START_S, "the first checkpoint record")
    kids = descendants(top.pid)
    assert _signal(top, kids, signal.SIGKILL) == -signal.SIGKILL
    held = Checkpoint(ck)
    assert len(held.done) >= 1 and held.skipped_lines == 0 and held.stale == 0
    p = subprocess.run([sys.executable, *args, "--runs", "1"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-1000:]
    assert "1 of 1 runs held, 0 to fly" in p.stderr and "0 flights" in p.stdout, (p.stdout, p.stderr)


def _soak_flying(tmp_path) -> tuple[subprocess.Popen, dict[int, str]]:
    """The soak, once its SITL reports OFFBOARD (the companion is flying), and its descendants."""
    top = _start(tmp_path, SOAK)
    kids = _children_up(top, ["companion fly", "-m sitl"])
    sitl = next(p for p in kids if "-m sitl" in cmdline(p))
    wait_until(lambda: "mode OFFBOARD" in stderr_text(sitl), START_S, "the SITL's OFFBOARD line (its stderr)")
    return top, kids


@pytest.mark.parametrize("args", [SOAK, FUZZ], ids=["soak", "fuzz"])
def test_launcher_sigkilled_while_starting_takes_its_companion_and_sitl_with_it(tmp_path, args):
    # before the flight: the companion waits for a heartbeat, the SITL has not armed its parent check
    top = _start(tmp_path, args)
    kids = _children_up(top, ["companion fly", "-m sitl"])
    assert _signal(top, kids, signal.SIGKILL) == -signal.SIGKILL


def test_sigtermed_fuzz_stops_both_sides_in_one_line(tmp_path):
    top = _start(tmp_path, FUZZ)
    kids = _children_up(top, ["companion fly", "-m sitl"])
    code = _signal(top, kids, signal.SIGTERM)
    _one_line_stop(tmp_path, code, signal.SIGTERM, "companion fuzz: stopped by SIGTERM")


def test_sigtermed_soak_stops_both_sides_and_reports(tmp_path):
    top, kids = _soak_flying(tmp_path)
    code = _signal(top, kids, signal.SIGTERM)
    _one_line_stop(tmp_path, code, signal.SIGTERM, "harness.soak: stopped by SIGTERM")
    out = (tmp_path / "stdout").read_text()
    assert out.startswith("soak: 60 s of sim time: completed=False"), out[:300]
    assert "stopped by SIGTERM: the companion and the SITL were stopped" in out, out
    assert "companion exit 143" in out, out          # it was flying: its own SIGTERM handling (128 + 15), not a kill


def test_sigtermed_fidelity_stops_its_flight_and_sitl_in_one_line(tmp_path):
    # GIVEN `companion fidelity` flying our side (its lockstep SITL and a `companion fly` it started)
    # WHEN it gets SIGTERM THEN both end, and it says so in one line with exit code 143
    top = _start(tmp_path, FIDELITY)
    kids = _children_up(top, ["companion fly", "-m sitl"])
    code = _signal(top, kids, signal.SIGTERM)
    _one_line_stop(tmp_path, code, signal.SIGTERM, "companion fidelity: stopped by SIGTERM")

"""Start a real PX4 SITL with SIH physics as a test peer; set parameters; wait until ready; stop.

Used by ``companion fidelity --peer px4`` and the ``px4`` tests (importable), and as a command:

    python tools/px4/px4sitl.py --bin /work/px4/build/bin/px4 [--netns auto|none] \
        [--param NAME=VALUE ...] [--delivery]

prints one JSON line ``{"ready": true, "url": ..., "netns": ..., "pid": ...}`` once PX4 is ready
to arm, then keeps PX4 running until SIGTERM/SIGINT, and stops it by PID.

PX4 runs headless (``PX4_SIM_MODEL=sihsim_quadx``, ``PX4_SIMULATOR=sihsim``, ``HEADLESS=1``) in
real time on its own clock. Its ports are fixed (offboard link: UDP 14580 → 14540, GCS 18570 →
14550), so by default (as root) it runs in its own network namespace (``ip netns``) with a
private /tmp (PX4's daemon socket ``/tmp/px4-sock-<instance>`` would collide otherwise); clients
reach it from inside that namespace (:func:`in_netns`, :meth:`Px4Sitl.wrap`). Without a
namespace it runs as instance ``i`` with ports 14580+i → 14540+i and MAVLink system id i+1.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["DELIVERY_SIH_PARAMS", "Px4Error", "Px4Sitl", "in_netns", "netns_available"]

# SIH set to the project's delivery vehicle (DESIGN §4; /work/shared/px4-reference/README.md)
DELIVERY_SIH_PARAMS: dict[str, float] = {
    "SIH_MASS": 2.0,      # kg
    "SIH_IXX": 0.022,     # kg·m²
    "SIH_IYY": 0.022,     # kg·m²
    "SIH_IZZ": 0.04,      # kg·m²
    "SIH_T_MAX": 9.56,    # N per rotor
    "SIH_Q_MAX": 0.114,   # N·m per rotor
    "SIH_L_ROLL": 0.2,    # m arm length
}
OFFBOARD_REMOTE_PORT = 14540     # PX4 sends its onboard/API link here (+ instance)
HIL_STATE_QUATERNION_ID = 115    # SIH ground truth (src/modules/mavlink/streams/HIL_STATE_QUATERNION.hpp)
GPS_GLOBAL_ORIGIN_ID = 49
PREARM_CHECK_BIT = 1 << 28       # MAV_SYS_STATUS_PREARM_CHECK in SYS_STATUS health: pre-arm checks pass
_CLONE_NEWNET = 0x40000000


class Px4Error(RuntimeError):
    """PX4 did not start, did not answer, refused a parameter or was not ready in time."""


def netns_available() -> bool:
    """True when this process may create network namespaces (root and ``ip``, ``unshare``)."""
    return os.geteuid() == 0 and shutil.which("ip") is not None and shutil.which("unshare") is not None


@contextlib.contextmanager
def in_netns(name: str | None):
    """Run the body in network namespace ``name`` (None: no change); sockets made inside stay there.

    Uses setns(2) on the calling thread (Python 3.11 has no ``os.setns``) and restores the
    original namespace on exit.
    """
    if not name:
        yield
        return
    libc = ctypes.CDLL(None, use_errno=True)
    with open("/proc/self/ns/net") as own, open(f"/var/run/netns/{name}") as target:
        if libc.setns(target.fileno(), _CLONE_NEWNET) != 0:
            raise Px4Error(f"setns({name}) failed: {os.strerror(ctypes.get_errno())}")
        try:
            yield
        finally:
            libc.setns(own.fileno(), _CLONE_NEWNET)


@dataclass
class Px4Sitl:
    """One PX4 SITL (SIH) process.

    Parameters
    ----------
    binary : path
        ``<build>/bin/px4``; its ``<build>/etc`` is the ROMFS.
    netns : bool
        Own network namespace (fixed ports, system id 1); else instance ``instance``.
    instance : int
        PX4 instance without a namespace: ports +instance, MAVLink system id instance+1.
    params : dict
        Set over MAVLink (PARAM_SET, read back) after boot.
    """

    binary: str
    netns: bool = True
    instance: int = 0
    params: dict = field(default_factory=dict)
    proc: subprocess.Popen | None = None
    ns_name: str | None = None
    workdir: str | None = None
    _log: object = None

    @property
    def port(self) -> int:
        """UDP port PX4's offboard link sends to (listen there: ``udpin:0.0.0.0:<port>``)."""
        return OFFBOARD_REMOTE_PORT + (0 if self.netns else self.instance)

    @property
    def sysid(self) -> int:
        return 1 if self.netns else self.instance + 1

    @property
    def url(self) -> str:
        return f"udpin:0.0.0.0:{self.port}"

    def wrap(self, cmd: list[str]) -> list[str]:
        """A command line that runs ``cmd`` where PX4's ports are (inside its namespace)."""
        return ["ip", "netns", "exec", self.ns_name, *cmd] if self.ns_name else list(cmd)

    def start(self) -> Px4Sitl:
        """Start PX4 headless; raise Px4Error if the binary or its ROMFS is missing."""
        binary = Path(self.binary).resolve()
        etc = binary.parent.parent / "etc"
        if not binary.is_file() or not etc.is_dir():
            raise Px4Error(f"not a PX4 SITL build: {binary} (needs {etc})")
        self.workdir = tempfile.mkdtemp(prefix="px4sitl-", dir="/var/tmp")
        env = dict(os.environ, PX4_SIM_MODEL="sihsim_quadx", PX4_SIMULATOR="sihsim", HEADLESS="1")
        px4 = [str(binary), "-d", "-w", self.workdir, str(etc)]
        if self.netns:
            if not netns_available():
                raise Px4Error("a network namespace needs root, ip and unshare (or use netns=False)")
            self.ns_name = f"px4sitl-{os.getpid()}-{int(time.monotonic() * 1000) % 100000}"
            subprocess.run(["ip", "netns", "add", self.ns_name], check=True)
            subprocess.run(["ip", "-n", self.ns_name, "link", "set", "lo", "up"], check=True)
            # ip netns exec → unshare → sh → exec px4: one PID; /tmp private to this PX4
            cmd = self.wrap(["unshare", "--mount", "sh", "-c",
                             'mount -t tmpfs tmpfs /tmp && exec "$@"', "sh", *px4])
        else:
            cmd = px4[:1] + ["-i", str(self.instance)] + px4[1:]
        self._log = open(Path(self.workdir) / "px4.log", "wb")  # noqa: SIM115  (open while PX4 runs)
        self.proc = subprocess.Popen(cmd, cwd=self.workdir, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT)
        return self

    def log_tail(self, n: int = 1500) -> str:
        try:
            return (Path(self.workdir) / "px4.log").read_text(errors="replace")[-n:]
        except (OSError, TypeError):
            return ""

    def connect(self):
        """A pymavlink connection on PX4's offboard link (made inside PX4's namespace)."""
        from pymavlink import mavutil
        with in_netns(self.ns_name):
            return mavutil.mavlink_connection(self.url, source_system=self.sysid + 200, source_component=190,
                                              dialect="common", autoreconnect=False)

    def stop(self) -> int | None:
        """SIGTERM then SIGKILL by PID, delete the namespace and the work directory."""
        rc = None
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGTERM)
                try:
                    self.proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            rc = self.proc.returncode
        if self._log is not None:
            self._log.close()
            self._log = None
        if self.ns_name:
            subprocess.run(["ip", "netns", "del", self.ns_name], check=False, capture_output=True)
            self.ns_name = None
        if self.workdir and os.environ.get("PX4SITL_KEEP") != "1":
            shutil.rmtree(self.workdir, ignore_errors=True)
        return rc

    def __enter__(self) -> Px4Sitl:  # noqa: PYI034
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _check_alive(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            raise Px4Error(f"PX4 exited (code {None if self.proc is None else self.proc.returncode}):\n"
                           f"{self.log_tail()}")


def _wait_msg(sitl: Px4Sitl, conn, types: list[str], timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sitl._check_alive()
        m = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and m.get_srcSystem() == sitl.sysid:
            return m
    raise Px4Error(f"PX4: no {what} within {timeout_s:.0f} s\n{sitl.log_tail()}")


def set_param(sitl: Px4Sitl, conn, name: str, value: float, timeout_s: float = 5.0) -> float:
    """PARAM_SET (REAL32) and wait for the PARAM_VALUE read-back; Px4Error if it differs."""
    from pymavlink import mavutil
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        conn.mav.param_set_send(sitl.sysid, 1, name.encode(), float(value),
                                mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
            if m is not None and m.param_id.rstrip("\x00") == name:
                if abs(m.param_value - value) > 1e-6 * max(1.0, abs(value)):
                    raise Px4Error(f"PX4 refused {name} = {value} (reads {m.param_value})")
                return m.param_value
        sitl._check_alive()
    raise Px4Error(f"PX4: no read-back of {name} within {timeout_s:.0f} s")


def request_stream(conn, sysid: int, msg_id: int, rate_hz: float) -> None:
    """SET_MESSAGE_INTERVAL on this link (fire and forget; PX4 answers with COMMAND_ACK)."""
    from pymavlink import mavutil
    conn.mav.command_long_send(sysid, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                               msg_id, 1e6 / rate_hz, 0, 0, 0, 0, 0)


def prepare(sitl: Px4Sitl, boot_timeout_s: float = 60.0, ready_timeout_s: float = 90.0,
            truth_hz: float = 50.0) -> None:
    """Wait for the heartbeat, set ``sitl.params`` (read back), stream SIH truth, wait until ready.

    Ready to arm: SYS_STATUS reports the pre-arm checks passing and a home position exists
    (EKF2 has a global position). Each wait is bounded and fails with PX4's log tail.
    """
    conn = sitl.connect()
    try:
        _wait_msg(sitl, conn, ["HEARTBEAT"], boot_timeout_s, "heartbeat on the offboard link")
        for name, value in sitl.params.items():
            set_param(sitl, conn, name, value)
        request_stream(conn, sitl.sysid, HIL_STATE_QUATERNION_ID, truth_hz)
        deadline = time.monotonic() + ready_timeout_s
        home = prearm = False
        while not (home and prearm):
            left = deadline - time.monotonic()
            if left <= 0:
                raise Px4Error(f"PX4 not ready to arm within {ready_timeout_s:.0f} s "
                               f"(home position: {home}, pre-arm checks: {prearm})\n{sitl.log_tail()}")
            m = _wait_msg(sitl, conn, ["SYS_STATUS", "HOME_POSITION"], left, "SYS_STATUS")
            if m.get_type() == "HOME_POSITION":
                home = True
            else:
                prearm = bool(m.onboard_control_sensors_health & PREARM_CHECK_BIT)
    finally:
        conn.close()


def _parse_params(items: list[str], delivery: bool) -> dict[str, float]:
    params = dict(DELIVERY_SIH_PARAMS) if delivery else {}
    for it in items:
        name, sep, value = it.partition("=")
        try:
            params[name.strip().upper()] = float(value)
        except ValueError:
            raise SystemExit(f"px4sitl: bad --param {it!r} (expected NAME=VALUE)") from None
        if not sep:
            raise SystemExit(f"px4sitl: bad --param {it!r} (expected NAME=VALUE)")
    return params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="px4sitl", description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.environ.get("PX4_SITL_BIN"), help="PX4 binary (default $PX4_SITL_BIN)")
    ap.add_argument("--netns", choices=("auto", "yes", "no"), default="auto",
                    help="own network namespace (auto: when root)")
    ap.add_argument("--instance", type=int, default=0, help="PX4 instance without a namespace")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--delivery", action="store_true", help="SIH set to the delivery vehicle")
    a = ap.parse_args(argv)
    if not a.bin:
        print("px4sitl: no PX4 binary (--bin or $PX4_SITL_BIN)", file=sys.stderr)
        return 2
    ns = netns_available() if a.netns == "auto" else a.netns == "yes"
    sitl = Px4Sitl(a.bin, netns=ns, instance=a.instance, params=_parse_params(a.param, a.delivery))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        sitl.start()
        prepare(sitl)
        print(json.dumps({"ready": True, "url": sitl.url, "netns": sitl.ns_name, "pid": sitl.proc.pid,
                          "sysid": sitl.sysid, "workdir": sitl.workdir}), flush=True)
        while not stop:
            sitl._check_alive()
            time.sleep(0.2)
    except Px4Error as e:
        print(f"px4sitl: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        pass
    finally:
        sitl.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

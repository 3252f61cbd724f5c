"""The one compiler shim for the hot-math kernels of both sides (plant, actuators, controllers).

``njit(fn)`` compiles ``fn`` with numba (``nopython``, ``cache=True``: the first call compiles or
loads the on-disk cache, later processes reuse it) or, when numba is missing or the environment
sets ``HGDO_NO_JIT=1``, returns ``fn`` itself, so the same source runs interpreted (slower, same
IEEE-754 arithmetic: no ``fastmath``). Kernels are small functions over float64 scalars and
arrays; the classes that hold state call them. A step that chains several classes' kernels runs
as one kernel over a few packed buffers (``pack_arrays``: the classes keep views of them; ``seg``:
a kernel's view of one slot), since every argument of a compiled call costs about 0.15 µs.

numba keys each kernel's cache on its own file only, so a kernel would keep a stale copy of a
kernel it calls from another file after that file changed (harness.mutants edits such files).
Hence the cache lives in a directory named by a hash of every kernel source file
(``KERNEL_SOURCES``): any edit there starts a fresh cache. ``NUMBA_CACHE_DIR``, when set, wins.

``COMPILED`` tells which of the two is in force. ``compile_stats()`` reports, per kernel that has
been called, how many signatures were compiled and the numba cache hits/misses; the first-call
time itself is measured by the caller (``companion bench``: its first step against later ones).
"""

from __future__ import annotations

import hashlib
import os
import statistics
from pathlib import Path
from types import ModuleType
from typing import Callable, Sequence, TypeVar

import numpy as np

__all__ = ["COMPILED", "njit", "kernels", "compile_stats", "replay_kernel_calls", "KERNEL_SOURCES",
           "cache_dir", "pack_arrays", "layout", "seg"]

F = TypeVar("F", bound=Callable)

# files and folders (relative to the project root) that hold kernels or code kernels call
KERNEL_SOURCES = ("mavlink_defs/jit.py", "sitl/plant", "sitl/actuators", "sitl/environment", "sitl/sensors.py",
                  "sitl/vehicle.py", "companion/control")
_ROOT = Path(__file__).resolve().parents[1]


def cache_dir() -> Path:
    """numba cache directory for the current kernel sources (module doc); a user cache when the
    tree is not writable."""
    h = hashlib.sha256()
    for rel in KERNEL_SOURCES:
        p = _ROOT / rel
        for f in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            if f.is_file():
                h.update(f.relative_to(_ROOT).as_posix().encode())
                h.update(f.read_bytes())
    name = f"numba-{h.hexdigest()[:16]}"
    base = _ROOT / "mavlink_defs" / "__pycache__"
    if not os.access(base if base.exists() else base.parent, os.W_OK):
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hgdo-kernels"
    return base / name


_DISABLED = os.environ.get("HGDO_NO_JIT", "") not in ("", "0")
try:
    if _DISABLED:
        raise ImportError("HGDO_NO_JIT set")
    import numba as _numba
except ImportError:          # numba absent or disabled: interpreted kernels
    _numba = None
else:
    if not os.environ.get("NUMBA_CACHE_DIR"):     # set here, not in os.environ: children hash their own tree
        _numba.config.CACHE_DIR = str(cache_dir())

COMPILED: bool = _numba is not None

_KERNELS: dict[str, Callable] = {}


def njit(fn: F) -> F:
    """Compile ``fn`` (numba nopython, ``cache=True``) or return it unchanged (see module doc)."""
    k = _numba.njit(cache=True)(fn) if _numba is not None else fn
    _KERNELS[f"{fn.__module__}.{fn.__qualname__}"] = k
    return k


def pack_arrays(owners: Sequence[tuple[object, str]]) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Lay the float64 arrays ``getattr(obj, name)`` back to back in one buffer and rebind each
    attribute to its view (same shape), so the objects and one compiled kernel share the state.

    Returns (buffer, [(start, stop)] per array, in order): the rows of a kernel's layout table
    (``seg``).
    """
    arrays = [np.asarray(getattr(o, n), dtype=np.float64) for o, n in owners]
    rows, k = [], 0
    for a in arrays:
        rows.append((k, k + a.size))
        k += a.size
    buf = np.zeros(k)
    for (o, n), a, (i, j) in zip(owners, arrays, rows):
        buf[i:j] = a.ravel()
        setattr(o, n, buf[i:j].reshape(a.shape))
    return buf, rows


def layout(rx: list, rp: list, nx: int, np_: int) -> np.ndarray:
    """Layout table (k, 2) int64 of buffers packed as owner X rows ``rx`` and P rows ``rp``: a
    component's first ``nx`` X slots, its ``np_`` P slots, then the rest of X's, then of P's (what a
    caller packed after the component)."""
    return np.array(rx[:nx] + rp[:np_] + rx[nx:] + rp[np_:], dtype=np.int64).reshape(-1, 2)


@njit
def seg(buf: np.ndarray, L: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of layout table ``L`` (k, 2) as a view of ``buf`` (``pack_arrays``)."""
    return buf[L[i, 0]:L[i, 1]]


def kernels() -> dict[str, Callable]:
    """Every kernel declared so far (imported modules only), by ``module.name``."""
    return dict(_KERNELS)


def compile_stats() -> dict[str, dict[str, int]]:
    """Per called kernel: ``signatures`` compiled, numba ``cache_hits`` and ``cache_misses``.

    Empty when interpreted. A miss means the first call compiled (no usable on-disk cache).
    """
    if _numba is None:
        return {}
    out: dict[str, dict[str, int]] = {}
    for name, k in _KERNELS.items():
        sigs = k.signatures
        if not sigs:
            continue
        st = k.stats
        out[name] = {"signatures": len(sigs), "cache_hits": int(sum(st.cache_hits.values())),
                     "cache_misses": int(sum(st.cache_misses.values()))}
    return out


def replay_kernel_calls(run: Callable[[], None], modules: Sequence[ModuleType | object], clock: Callable[[], float],
                        calls: int = 2000, batch: int = 50) -> dict[str, float]:
    """Median time [s] per call of each kernel that ``run()`` calls by a global of ``modules``
    (or by an attribute of any object given there, e.g. a controller's ``_step_kernel``).

    ``run`` is executed once with those globals wrapped to record each kernel's last arguments;
    then every recorded call is replayed ``calls`` times in batches of ``batch`` and timed with
    ``clock`` (seconds, passed in: this module does no I/O). Kernels that mutate state in place
    keep doing so on the replay, which costs the same. Key ``"total"`` sums the medians.
    """
    known = {id(k) for k in _KERNELS.values()}
    seen: dict[str, tuple] = {}
    patched: list[tuple[ModuleType, str, Callable]] = []

    def spy(name: str, f: Callable) -> Callable:
        def call(*a):
            seen[name] = a
            return f(*a)
        return call
    for m in modules:
        for name, f in list(vars(m).items()):
            if id(f) in known:
                patched.append((m, name, f))
                setattr(m, name, spy(name, f))
    try:
        run()
    finally:
        for m, name, f in patched:
            setattr(m, name, f)
    out: dict[str, float] = {}
    for _m, name, f in patched:
        if name not in seen or name in out:
            continue
        a, ts = seen[name], []
        for _ in range(max(1, calls // batch)):
            t0 = clock()
            for _ in range(batch):
                f(*a)
            ts.append((clock() - t0) / batch)
        out[name] = statistics.median(ts)
    out["total"] = sum(out.values())
    return out

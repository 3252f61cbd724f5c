"""The link-impairment model (seeded statistics) and its UDP proxy over loopback."""

from __future__ import annotations

import socket
import struct
import time

import numpy as np
import pytest

from mavlink_defs.impair import ImpairSpec, Impairment, Proxy, parse_spec


def test_spec_parses_and_bad_specs_name_key_value_and_range():
    s = parse_spec("loss=0.1,latency_ms=20,jitter_ms=10,seed=1")
    assert (s.loss, s.latency_ms, s.jitter_ms, s.seed, s.dup, s.reorder) == (0.1, 20.0, 10.0, 1, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"loss=1\.5 outside \[0, 1\]"):
        parse_spec("loss=1.5")
    with pytest.raises(ValueError, match="unknown key 'lag'"):
        parse_spec("lag=3")
    with pytest.raises(ValueError, match="latency_ms='x' is not a number"):
        parse_spec("latency_ms=x")


def test_model_statistics_match_the_spec_and_are_seeded():
    spec = parse_spec("loss=0.1,latency_ms=20,jitter_ms=10,dup=0.05,reorder=0.02,seed=3")
    n = 20000
    imp = Impairment(spec, np.random.default_rng(3))
    out = [imp.delays_s() for _ in range(n)]
    lost = sum(1 for d in out if not d) / n
    dup = sum(1 for d in out if len(d) == 2) / n
    delays = np.array([x for d in out for x in d])
    immediate = float(np.mean(delays == 0.0))
    # binomial 4σ bands at n = 20000: ±0.0085 on 0.1, ±0.006 on 0.05, ±0.004 on 0.02
    assert abs(lost - 0.1) < 0.0085
    assert abs(dup - 0.05 * 0.9) < 0.006
    assert abs(immediate - 0.02) < 0.004
    late = delays[delays > 0.0]
    assert late.min() >= 0.010 and late.max() <= 0.030          # 20 ± 10 ms, uniform
    assert abs(late.mean() - 0.020) < 0.0005                    # 4σ of a uniform(10, 30) ms mean at n ≈ 18600
    again = Impairment(spec, np.random.default_rng(3))
    assert [again.delays_s() for _ in range(200)] == out[:200]  # same seed, same fates


def _drain(sock, into, until):
    while time.monotonic() < until:
        try:
            into.append((time.monotonic(), sock.recv(2048)))
        except BlockingIOError:
            return


def test_proxy_over_loopback_loses_delays_duplicates_and_reorders_both_ways():
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)     # side B listens (the companion's udpin)
    b.bind(("127.0.0.1", 0))
    b.setblocking(False)
    proxy = Proxy(("127.0.0.1", 0), b.getsockname(), parse_spec("loss=0.2,latency_ms=5,jitter_ms=4,dup=0.1,seed=7"))
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)     # side A sends to the proxy (the SITL's udpout)
    a.setblocking(False)
    try:
        got_b: list = []
        got_a: list = []
        sent_at = {}
        n = 1000
        for i in range(n):
            sent_at[i] = time.monotonic()
            a.sendto(struct.pack("<I", i), proxy.listen_addr)
            proxy.step(0.0)
            _drain(b, got_b, time.monotonic() + 0.0005)
            time.sleep(0.0005)      # pacing the sender (not synchronisation): ~1 kHz like a telemetry stream
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and proxy._q:
            proxy.step(0.005)
            _drain(b, got_b, time.monotonic() + 0.001)
        proxy.step(0.0)
        _drain(b, got_b, time.monotonic() + 0.01)
        seqs = [struct.unpack("<I", d)[0] for _, d in got_b]
        # ≈ 0.8 × (1 + 0.1) × 1000 = 880 arrive; ±60 is > 4σ of the binomial spreads
        assert abs(len(seqs) - 880) < 60, len(seqs)
        assert len(set(seqs)) < len(seqs)                               # duplicates arrived
        assert abs(len(set(seqs)) - 800) < 55                           # 20 % lost
        assert any(x > y for x, y in zip(seqs, seqs[1:]))               # reordered by the jitter
        lat = [t - sent_at[struct.unpack("<I", d)[0]] for t, d in got_b]
        assert min(lat) >= 0.001 - 1e-4 and np.median(lat) < 0.05       # ≥ 5 − 4 ms; loopback adds little
        # and back: B answers the proxy's own socket, the proxy forwards to A's address
        src = proxy.sb.getsockname()
        for i in range(200):
            b.sendto(struct.pack("<I", 10_000 + i), src)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline and len(got_a) < 140:
            proxy.step(0.005)
            _drain(a, got_a, time.monotonic() + 0.001)
        assert 130 <= len(got_a) <= 240, len(got_a)                     # 200 × 0.8 × 1.1 ≈ 176, wide band
        assert proxy.counts["dropped"] > 0 and proxy.counts["duplicated"] > 0
    finally:
        proxy.close()
        a.close()
        b.close()


def test_spec_default_is_a_transparent_relay():
    imp = Impairment(ImpairSpec(), np.random.default_rng(0))
    assert all(imp.delays_s() == [0.0] for _ in range(100))

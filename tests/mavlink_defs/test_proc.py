"""``mavlink_defs.proc``: SIGTERM / SIGINT as one ``Stopped`` exception (the launchers' clean stop)."""

from __future__ import annotations

import signal

import pytest

from mavlink_defs.proc import Stopped, stop_on_signals


@pytest.fixture
def handlers():
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    yield
    for s, h in saved.items():
        signal.signal(s, h)


def test_sigterm_raises_stopped_once_and_later_signals_are_ignored(handlers):
    stop_on_signals()
    with pytest.raises(Stopped) as e:
        signal.raise_signal(signal.SIGTERM)
    assert (e.value.name, e.value.exit_code) == ("SIGTERM", 143)
    assert isinstance(e.value, KeyboardInterrupt)      # unwinds like Ctrl-C
    try:                                      # during the clean-up: ignored, not a second Stopped
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGTERM)
    except Stopped:
        pytest.fail("a second signal raised Stopped again, in the middle of the clean-up")
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN


def test_sigint_exit_code_is_the_shells():
    assert Stopped(signal.SIGINT).exit_code == 130 and Stopped(signal.SIGINT).name == "SIGINT"

"""Stop signals are noted inside ``StopsOnSignal.stop_signals`` and the handlers before come back."""

from __future__ import annotations

import os
import signal
from pathlib import Path

from uavswarm.rl.stopping import RunInterruptedError, StopsOnSignal


def test_a_signal_inside_is_noted_not_acted_on_and_the_handlers_before_come_back():
    seen = []
    before = signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    try:
        loop = StopsOnSignal()
        with loop.stop_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            assert loop.stop_signal == signal.SIGTERM and seen == []
            error = loop.interrupted("after round 3", Path("run/checkpoint.pt"))
        assert isinstance(error, RunInterruptedError) and error.exit_code == 128 + signal.SIGTERM
        assert str(error) == (
            "stopped by SIGTERM after round 3: checkpoint saved in run/checkpoint.pt; run the same command to resume"
        )
        os.kill(os.getpid(), signal.SIGTERM)  # outside: the handler before
        assert seen == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGINT) is not loop._on_signal
    finally:
        signal.signal(signal.SIGTERM, before)

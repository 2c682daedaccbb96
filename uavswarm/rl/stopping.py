"""Stopping a run by SIGINT or SIGTERM at a boundary of its loop, where its state is whole.

Every resumable loop (:class:`~uavswarm.rl.experiment.Experiment`, the generalist's DQN run,
expert stage and fine-tuning) is a :class:`StopsOnSignal`: inside ``with self.stop_signals():``
a signal is only noted in ``stop_signal``; the loop checks it where a checkpoint holds
everything, saves one and raises :meth:`StopsOnSignal.interrupted`, so that the same command
resumes exactly. The handlers before are restored on the way out.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from uavswarm.errors import UavswarmError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class RunInterruptedError(UavswarmError):
    """SIGINT or SIGTERM stopped the run after its state was saved."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.exit_code = 128 + signum  # the shell's convention for a death by signal


class StopsOnSignal:
    """A loop that SIGINT and SIGTERM stop at its next boundary (see the module docstring)."""

    stop_signal: int | None = None

    def _on_signal(self, signum, frame) -> None:
        self.stop_signal = signum

    @contextmanager
    def stop_signals(self) -> Iterator[None]:
        """While inside, SIGINT and SIGTERM only set ``stop_signal``."""
        previous = {s: signal.signal(s, self._on_signal) for s in STOP_SIGNALS}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    def interrupted(
        self, when: str, checkpoint: Path, resume: str = "run the same command to resume"
    ) -> RunInterruptedError:
        """The error to raise once the checkpoint is saved: ``stopped by SIGTERM <when>: ...``."""
        assert self.stop_signal is not None
        name = signal.Signals(self.stop_signal).name
        return RunInterruptedError(
            f"stopped by {name} {when}: checkpoint saved in {checkpoint}; {resume}", self.stop_signal
        )

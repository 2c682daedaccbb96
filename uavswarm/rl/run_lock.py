"""One writer per run directory: a lock file holding the training process's id."""

from __future__ import annotations

import os
from pathlib import Path

from uavswarm.errors import UavswarmError

LOCK_FILE = "run.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


class RunLock:
    """Hold ``out_dir/run.lock`` while training into ``out_dir``.

    A lock left by a process that died (SIGKILL, a crash) is taken over; one held by a live
    process is one clear error, so two jobs never write one folder at once.
    """

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / LOCK_FILE

    def __enter__(self) -> RunLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                holder = self._holder()
                if holder is not None and holder != os.getpid() and _alive(holder):
                    raise UavswarmError(
                        f"{self.path.parent} is being trained into by process {holder}; "
                        "wait for it or choose another run directory"
                    ) from None
                self.path.unlink(missing_ok=True)  # a stale lock of a dead process
                continue
            with os.fdopen(fd, "w") as f:
                f.write(str(os.getpid()))
            return self
        raise UavswarmError(f"cannot take the lock {self.path}")

    def _holder(self) -> int | None:
        try:
            return int(self.path.read_text().strip())
        except (OSError, ValueError):
            return None

    def __exit__(self, *exc) -> None:
        if self._holder() == os.getpid():
            self.path.unlink(missing_ok=True)

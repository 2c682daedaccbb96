"""Writing a set of files all or nothing: each through a temporary file and ``os.replace``.

Everything is rendered in memory before the first byte is written; if a write fails, the
temporary files are removed and the files already replaced are put back as they were (removed
when they are new), so an error never leaves a partial file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from uavswarm.errors import UavswarmError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_all(files: dict[Path, bytes]) -> list[Path]:
    """Write every ``path: content`` atomically; return the paths in order.

    Raises:
        UavswarmError: a file or its directory cannot be written (nothing is left behind).
    """
    done: list[tuple[Path, bytes | None]] = []  # each replaced path and what it held before
    made: list[Path] = []
    try:
        for path, content in files.items():
            path = Path(path)
            if not path.parent.is_dir():
                missing = [p for p in (path.parent, *path.parent.parents) if not p.exists()]
                path.parent.mkdir(parents=True, exist_ok=True)
                made += missing
            before = path.read_bytes() if path.is_file() else None
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            try:
                with os.fdopen(fd, "wb") as handle:
                    handle.write(content)
                os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
            done.append((path, before))
    except OSError as error:
        for path, before in reversed(done):
            if before is None:
                path.unlink(missing_ok=True)
            else:
                path.write_bytes(before)
        for directory in made:  # deepest first
            if directory.is_dir() and not any(directory.iterdir()):
                directory.rmdir()
        raise UavswarmError(f"cannot write {error.filename or 'the files'}: {error.strerror or error}") from None
    return [path for path, _ in done]

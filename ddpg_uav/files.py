"""Files written whole or not at all: :func:`atomic_path` and :func:`atomic_write`, the package's one way to
replace a file (reports, figures, exported policies, job status), below every layer that writes one."""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A new temporary file beside ``path`` for a writer to fill; renamed over ``path`` when the block ends
    without an error (removed otherwise). A reader never sees half a file, and a symlink planted at ``path``
    is replaced by the file, never written through."""
    path = Path(path)
    while True:  # a new file (O_EXCL), with the permissions the umask gives any file, as open("w") would
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:
            continue
    try:
        yield tmp
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(path: Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`atomic_path`; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)
    return Path(path)

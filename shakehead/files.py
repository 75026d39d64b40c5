"""Small shared helpers: atomic file output and the content hash.

Atomic output: write under a hidden temporary name, then rename.

A crash or a kill at any moment leaves either the old file, the complete
new one, or a hidden ``.name.partial-*`` file; never a truncated file under
the real name.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import signal
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ._faults import fault
from .errors import RenderError, UsageError

_OWNER = [secrets.token_hex(6)]  # this process's token (a list: set_owner_token changes it in place)


def owner_token() -> str:
    """The random token that names this process's job (its record, its claims, its partial files): unique
    where host names and pids are not (containers of one hostname, each pid 1 in its own namespace)."""
    return _OWNER[0]


def set_owner_token(token: str) -> None:
    """Write partial files as ``token``'s (a Dask worker writing the frames of the client's job)."""
    _OWNER[0] = token


def partial_path(path: str | Path) -> Path:
    """The hidden temporary name beside ``path`` that this process writes before renaming:
    ``.NAME.partial-HOST-PID-TOKEN``, so that a job sharing the folder knows whose it is (the token,
    :func:`owner_token`) and a person which host made it."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial-{socket.gethostname()}-{os.getpid()}-{owner_token()}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` on success.

    On an exception the temporary file is removed and the exception goes on.
    """
    path = Path(path)
    tmp = partial_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
        if fault("kill_after") == path.name:  # the test suite's kill between a frame's two files
            os.kill(os.getpid(), signal.SIGKILL)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_output(path: str | Path, text: str, what: str = "output") -> None:
    """Write a report the way tools write them, to ``path`` as given: a regular file (or a new one)
    atomically; a symlink followed and its target written so; a device or a pipe (``/dev/stdout``,
    ``/dev/full``) written in place, never replaced by a file.

    Raises
    ------
    UsageError
        If ``path`` is a folder, or cannot be written (naming it and why, in one line).
    """
    path = Path(path)
    try:
        target = path.resolve() if path.is_symlink() else path
        if target.is_dir():
            raise UsageError(f"{what} {path}: is a folder; give a file name")
        if target.exists() and not target.is_file():
            with open(target, "w", encoding="utf-8") as f:
                f.write(text)
            return
        ensure_dir(target.parent)
        write_text(target, text)
    except RenderError as err:
        raise UsageError(f"{what} {path}: {err}") from None
    except OSError as err:
        raise UsageError(f"{what} {path}: cannot write ({err.strerror or err})") from None


def ensure_dir(path: str | Path) -> Path:
    """Create the folder ``path`` (and its parents) or raise RenderError naming it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RenderError(f"{path}: cannot create output folder ({err.strerror or err})") from err
    if not os.access(path, os.W_OK | os.X_OK):
        raise RenderError(f"{path}: output folder is not writable")
    return path


def json_digest(obj: Any) -> str:
    """sha256 (hex) of ``obj`` as JSON with sorted keys: the project's one content hash."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()

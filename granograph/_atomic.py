"""Atomic file replacement: write to a temporary file in the target folder, then rename."""
from __future__ import annotations

import contextlib
import os
import tempfile


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_open(path, mode: str = "wb", suffix: str = "", newline: str | None = None):
    """Open a temporary file beside ``path``; on success rename it to ``path``.

    A writer that fails or is killed never leaves a truncated ``path`` behind
    (the temporary file is removed on failure). The file gets the usual
    permissions (``0o666 & ~umask``), not ``mkstemp``'s 0600. Text modes
    write UTF-8; ``newline`` is :func:`open`'s (``""`` for the :mod:`csv`
    module, which writes its own line ends).
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=suffix, dir=folder)
    except OSError as err:  # name the file asked for, not the temporary one
        raise type(err)(err.errno, err.strerror, path) from None
    try:
        kw = {} if "b" in mode else {"encoding": "utf-8", "newline": newline}
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise

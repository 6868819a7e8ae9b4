"""The user's files on disk: only regular files are read, and a file written is replaced whole or not at all.

A FIFO, a socket or a device (``/dev/zero``, also behind a symlink) given where a file belongs would
block a reader forever or feed it without end; it is refused by name before anything is read. A
write goes to a temporary file beside the target, replaced onto it once complete, so a full disk or a
read-only directory leaves the file the user had (or none) and never half a file.
"""

from __future__ import annotations

import contextlib
import os
import stat
import uuid
from pathlib import Path

from collector_model.errors import InputError

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"))


def not_regular(mode):
    """What a file of this ``st_mode`` is when it is not a regular file ("a FIFO (named pipe)", ...), else None."""
    if stat.S_ISREG(mode):
        return None
    return next((kind for test, kind in _KINDS if test(mode)), "not a regular file")


def _refusal(path, kind, name):
    return InputError(f"the path is {kind}, not a regular file; it is not read", file=name or str(path),
                      expected="a regular file")


def check_regular_file(path, name=None):
    """Refuse a path that is not a regular file (symlinks followed); returns its ``os.stat_result``.

    Parameters
    ----------
    path : str or pathlib.Path
    name : str, optional
        File name shown in the message (default: the path).

    Raises
    ------
    InputError
        For a FIFO, socket, device or directory; OSError (with the file name) for a missing file.
    """
    st = os.stat(path)
    kind = not_regular(st.st_mode)
    if kind:
        raise _refusal(path, kind, name)
    return st


@contextlib.contextmanager
def open_regular(path, name=None):
    """A binary file object of a regular file; anything else refused without blocking (see :func:`check_regular_file`).

    The file is opened non-blocking and checked on its descriptor, so a FIFO put in its place
    between a check and the open cannot block the reader either.
    """
    check_regular_file(path, name)
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    try:
        kind = not_regular(os.fstat(fd).st_mode)
        if kind:
            raise _refusal(path, kind, name)
        fh = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with fh:
        yield fh


def read_regular_bytes(path, name=None, limit=None):
    """The bytes of a regular file (its first ``limit`` bytes, if given); a FIFO, socket or device is refused by name
    (InputError), never read."""
    with open_regular(path, name) as fh:
        return fh.read(-1 if limit is None else int(limit))


def write_file(path, data, encoding="utf-8"):
    """Write ``data`` (str or bytes) to ``path`` whole: a temporary file beside it, then replaced onto it.

    A path that is a device or a FIFO (``/dev/stdout``) is written to directly: it cannot be replaced,
    and it holds no file to lose.

    Raises
    ------
    InputError
        Naming the file when it cannot be written (no space, read-only, missing directory, a directory);
        nothing is left behind.
    """
    path = Path(path)
    raw = data.encode(encoding) if isinstance(data, str) else bytes(data)
    try:
        st = os.stat(path)
    except OSError:
        st = None
    try:
        if st is not None and not_regular(st.st_mode) and not stat.S_ISDIR(st.st_mode):
            with open(path, "wb") as fh:
                fh.write(raw)
            return
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(21, "Is a directory")
        real = Path(os.path.realpath(path))  # through a symlink the file it points to is replaced, not the link
        tmp = real.with_name(f".{real.name}.{uuid.uuid4().hex[:8]}.tmp")
        try:
            with open(tmp, "xb") as fh:  # created as any new file is (the umask applies)
                fh.write(raw)
            if st is not None:
                with contextlib.suppress(OSError):  # keep the permissions the user gave the file
                    os.chmod(tmp, stat.S_IMODE(st.st_mode))
            os.replace(tmp, real)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    except OSError as exc:
        raise InputError(f"cannot write it ({exc.strerror or type(exc).__name__}); nothing was written",
                         file=str(path), expected="a writable path with free space") from None

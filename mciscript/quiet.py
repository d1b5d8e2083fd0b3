"""Silencing what C and C++ libraries print on the process's own stdout and stderr.

PyBullet prints its build line and its OpenGL set-up, and urdfdom its parse
errors, straight to file descriptors 1 and 2: past Python's sys.stdout, so
into a program's output. `quiet(fd)` points the descriptor at /dev/null for a
moment. A descriptor the shell closed (`2>&-`) is left as it is.
"""

from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def quiet(fd: int):
    """Send what is written on file descriptor `fd` (1 or 2) to /dev/null meanwhile."""
    stream = sys.stdout if fd == 1 else sys.stderr
    if stream is not None:
        stream.flush()  # what Python wrote before still goes out
    try:
        saved = os.dup(fd)
    except OSError:  # closed: nothing to silence
        yield
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            try:
                yield
            finally:
                _flush_c_stdio()  # what C buffered meanwhile goes to /dev/null, not out later
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _flush_c_stdio() -> None:
    import ctypes

    ctypes.CDLL(None).fflush(None)

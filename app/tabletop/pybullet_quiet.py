"""PyBullet, imported without the line its C module prints at import ("pybullet build time:
...", on stderr), which lands in the middle of the service's JSON log lines. Import it from here:
`from app.tabletop.pybullet_quiet import pybullet as p`."""

from __future__ import annotations

import ctypes
import os
import sys


def _import_quietly():
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = (os.dup(1), os.dup(2))
    except (OSError, ValueError):  # no real stdout/stderr (an embedding host): nothing to hide
        import pybullet

        return pybullet
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet

        ctypes.CDLL(None).fflush(None)  # whatever C's stdio still buffers goes with it
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return pybullet


pybullet = _import_quietly()

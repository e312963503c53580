"""PyBullet, imported without the build-time banner it writes to stderr.

The banner would break the command line's promise of one line on stderr for bad input.
Every module of the project imports `p` from here.
"""

from __future__ import annotations

import os


def _import_quietly():
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet

        return pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


p = _import_quietly()

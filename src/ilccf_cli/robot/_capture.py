"""Capture what C libraries write to the process's standard error (file descriptor 2).

urdfdom, under pinocchio's URDF parser, prints its own error lines with ``fprintf(stderr)``, which
Python's ``sys.stderr`` does not see. :func:`c_stderr` points fd 2 at a temporary file for the
duration of a block and gives back the lines, so that they can be folded into one error line.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def c_stderr() -> Iterator[list[str]]:
    """Within the block, fd 2 goes to a temporary file; the list holds its lines afterwards."""
    lines: list[str] = []
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 at all: nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace")
            lines.extend(line.strip() for line in text.splitlines() if line.strip())

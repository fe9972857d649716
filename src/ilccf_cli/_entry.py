"""The console script: take over SIGINT and SIGTERM before the heavy imports, then run the CLI.

Importing pinocchio, h5py and scipy takes a second or more; a Ctrl-C in that time would otherwise
end in a KeyboardInterrupt traceback. At the end the process leaves with ``os._exit`` once its
output is flushed: the interpreter's own shutdown would put Python's signal handlers back, and a
Ctrl-C in that last moment would end the process by SIGINT instead of with its exit code. Every
file the commands write is closed by then.
"""

from __future__ import annotations

import os
import sys


def main() -> None:
    """Entry point of ``ilccf``."""
    from ilccf_cli._signals import INTERRUPTS

    INTERRUPTS.install()
    from ilccf_cli.cli import main as cli_main

    code: object = 0
    try:
        cli_main()
    except SystemExit as exc:
        code = exc.code
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    os._exit(code)

"""SIGINT and SIGTERM: stop at the next safe point, or at once on the second signal.

Python's own SIGINT handler raises KeyboardInterrupt wherever the interpreter happens to be. Raised
inside a weakref callback or a ``__del__`` (h5py and pinocchio run many) it is printed as
"Exception ignored in …" and lost, and the run goes on. So while a run is writing a file the
handler raised nothing: it records the signal, and the run loop calls :meth:`Interrupts.check` at
its safe points (every 64 samples of the plant pass, after each stored execution), which raises
:class:`Interrupted` there. Outside a run (start-up, validate, report) nothing needs protecting:
the first signal stops the process at once with one line and exit code 128 + signal number.

The second signal during a run stops at once too: the hook the run registered (the run writer's
:meth:`~ilccf_cli.storage.RunWriter.abandon`) leaves the file readable and names what it kept.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """Raised at a safe point after SIGINT or SIGTERM; exit code 128 + the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM."""
        return 128 + self.signum


class Interrupts:
    """The process's SIGINT/SIGTERM policy (one instance, :data:`INTERRUPTS`)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.count = 0
        self._deferred = 0
        self._hard_stop: Callable[[], str] | None = None
        self._cleanups: list[Callable[[], None]] = []
        self._leaving = False

    def install(self) -> None:
        """Take over SIGINT and SIGTERM (main thread only; elsewhere Python's defaults stay)."""
        try:
            for signum in SIGNALS:
                signal.signal(signum, self._handler)
        except ValueError:  # not the main thread
            pass

    @contextmanager
    def installed(self) -> Iterator[None]:
        """Take over SIGINT and SIGTERM for a block (one command), then put back what was there."""
        try:
            previous = {signum: signal.getsignal(signum) for signum in SIGNALS}
            self.install()
        except ValueError:  # not the main thread
            yield
            return
        self.reset()
        try:
            yield
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    def reset(self) -> None:
        """Forget a recorded signal (a new command in the same process)."""
        self.signum, self.count = None, 0
        self._leaving = False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if self._leaving:
            return  # the stop is under way and has said so (leaving, stop_now)
        self.count += 1
        if self.signum is None:
            self.signum = signum
        if self._deferred and self.count == 1:
            return  # honoured at the next safe point (check)
        self.stop_now(signum)

    def stop_now(self, signum: int) -> None:
        """Leave at once: run the registered hook, print one line, exit 128 + signum."""
        self._leaving = True  # a further signal must not print a second line (see leaving)
        name = signal.Signals(signum).name
        again = " again" if self.count > 1 else ""
        detail = ""
        if self._hard_stop is not None:
            try:
                detail = self._hard_stop()
            except BaseException as exc:  # noqa: BLE001 - nothing may stop the exit now
                detail = f"the run file could not be closed ({exc})"
        for cleanup in self._cleanups:
            try:
                cleanup()
            except BaseException:  # noqa: BLE001, S110 - nothing may stop the exit now
                pass
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException:  # noqa: BLE001, S110
                pass
        detail = f"; {detail}" if detail else ""
        line = f"\nerror: interrupted{again} ({name}): stopped at once{detail}\n"
        try:
            os.write(2, line.encode())
        finally:
            os._exit(128 + signum)

    def leaving(self) -> None:
        """An interrupted command is saying so and leaving: later signals are ignored.

        Its one line names what was kept; a second signal from here on would print a second
        line ("interrupted again") for a stop that is already happening. The process leaves with
        the first signal's exit code (the console script's ``os._exit``). A flag, not a signal
        mask: the kernel may deliver a signal to any thread that does not block it, and Python
        runs its handler in the main thread whichever thread took it.
        """
        self._leaving = True

    def check(self) -> None:
        """Raise :class:`Interrupted` if a signal has arrived (call at safe points)."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def hook(self, hard_stop: Callable[[], str]) -> None:
        """Serve a second signal with ``hard_stop`` until the enclosing :meth:`deferred` ends."""
        self._hard_stop = hard_stop

    @contextmanager
    def telling(self, what: Callable[[], str]) -> Iterator[None]:
        """Within the block a stop at once names ``what()`` (what was kept) in its one line."""
        previous = self._hard_stop
        self._hard_stop = what
        try:
            yield
        finally:
            self._hard_stop = previous

    @contextmanager
    def cleanup(self, action: Callable[[], None]) -> Iterator[None]:
        """Within the block, a stop at once also runs ``action`` (removing a lock file, say)."""
        self.add_cleanup(action)
        try:
            yield
        finally:
            self.drop_cleanup(action)

    def add_cleanup(self, action: Callable[[], None]) -> None:
        """From now until :meth:`drop_cleanup`, a stop at once also runs ``action``.

        For an object whose cleanup does not follow a block (a run writer's temporary file lives
        from the writer's creation until its first execution or its commit).
        """
        self._cleanups.append(action)

    def drop_cleanup(self, action: Callable[[], None]) -> None:
        """Forget ``action`` (registered with :meth:`add_cleanup`; nothing if it is not there)."""
        if action in self._cleanups:
            self._cleanups.remove(action)

    @contextmanager
    def deferred(self, hard_stop: Callable[[], str] | None = None) -> Iterator[None]:
        """Within the block a first signal waits for :meth:`check`; ``hard_stop`` serves a second.

        ``hard_stop`` returns what was kept (one phrase for the error line); it runs inside the
        signal handler, so it must not wait on anything.
        """
        previous = self._hard_stop
        self._deferred += 1
        if hard_stop is not None:
            self._hard_stop = hard_stop
        try:
            yield
        finally:
            self._deferred -= 1
            self._hard_stop = previous


INTERRUPTS = Interrupts()

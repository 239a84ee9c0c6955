"""Interrupts that stop a run between steps instead of inside a library call.

Python's default SIGINT handler raises ``KeyboardInterrupt`` wherever the interpreter is, which
inside a numba kernel surfaces as ``SystemError: ... returned a result with an exception set``,
and SIGTERM kills the process at once. :func:`stop_on_signals` replaces both handlers for a block:
the first SIGINT or SIGTERM only records the signal, and the step loop
(:meth:`~descswarm_geo.simulation.Simulation.run`) checks it between steps, so the run ends after
the current step and its files are written whole. A second signal aborts at once (a
``KeyboardInterrupt``), and the atomic writes of :mod:`descswarm_geo.fileio` still leave only
whole files.

This module depends on nothing else in the package.
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = [
    "EXIT_CODES",
    "Aborted",
    "Interrupted",
    "StopFlag",
    "raise_on_signals",
    "stop_on_signals",
]

#: exit code of a run stopped by each signal (128 + signal number, the shell's convention)
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


class Aborted(KeyboardInterrupt):
    """A second signal: stop at once. ``exit_code`` is the signal's (130 SIGINT, 143 SIGTERM)."""

    def __init__(self, signum):
        super().__init__(f"aborted by a second {signal.Signals(signum).name}")
        self.signum = signum
        self.exit_code = EXIT_CODES.get(signum, 128 + int(signum))


class Interrupted(KeyboardInterrupt):
    """The first signal where stopping means leaving the current wait at once (a sweep's loop
    over finished runs): raised like Ctrl-C, with the signal's ``exit_code``."""

    def __init__(self, signum):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum
        self.exit_code = EXIT_CODES.get(signum, 128 + int(signum))


class StopFlag:
    """Which signal asked the run to stop, if any (``signum`` is None until one does)."""

    def __init__(self):
        self.signum = None

    def __call__(self) -> bool:
        """True once a stop was requested (the callable the step loop polls)."""
        return self.signum is not None

    @property
    def exit_code(self) -> int | None:
        return None if self.signum is None else EXIT_CODES.get(self.signum, 128 + int(self.signum))

    @property
    def name(self) -> str | None:
        return None if self.signum is None else signal.Signals(self.signum).name


@contextlib.contextmanager
def stop_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block the first of ``signals`` sets the yielded :class:`StopFlag`; a second
    one raises :class:`Aborted` (a ``KeyboardInterrupt``). Handlers are restored on exit.
    Outside the main thread (where Python cannot install handlers) the flag is yielded and
    never set.

    Examples
    --------
    >>> import os, signal
    >>> with stop_on_signals() as stop:
    ...     os.kill(os.getpid(), signal.SIGTERM)
    ...     requested = stop()
    >>> requested, stop.exit_code
    (True, 143)
    """
    flag = StopFlag()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        if flag.signum is not None:
            raise Aborted(signum)
        flag.signum = signum

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield flag
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def raise_on_signals(signals=(signal.SIGINT, signal.SIGTERM)):
    """Within the block the first of ``signals`` raises :class:`Interrupted` (a
    ``KeyboardInterrupt``), a later one :class:`Aborted`; handlers are restored on exit.

    For code that waits in Python (a sweep waiting for its runs), not inside a numba kernel:
    SIGTERM then unwinds like Ctrl-C, through the ``finally`` blocks that write whole files,
    instead of killing the process.  Outside the main thread nothing is installed.

    Examples
    --------
    >>> import os, signal
    >>> try:
    ...     with raise_on_signals():
    ...         os.kill(os.getpid(), signal.SIGTERM)
    ... except Interrupted as exc:
    ...     exc.exit_code
    143
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    seen = []

    def handler(signum, frame):
        seen.append(signum)
        raise Interrupted(signum) if len(seen) == 1 else Aborted(signum)

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)

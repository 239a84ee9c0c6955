"""Progress of a long loop on stderr: steps of a run, runs of a sweep.

One implementation for ``descswarm run`` and ``descswarm sweep``
(:class:`Progress`).  On a terminal it is a ``tqdm`` bar with the rate and the
time left; anywhere else (a log file, a pipe, a batch system) it writes whole
lines, one each ~10 % of the work and at least one each ~10 s, so a log holds
separate, time-ordered lines and never a run of carriage returns.

Examples
--------
>>> import io
>>> log = io.StringIO()
>>> bar = Progress(4, label="fig3", stream=log, every_percent=50)
>>> for k in range(5):
...     bar.update(k, J=1.0 / (k + 1))
>>> bar.close()
>>> [line.split(" [")[0] for line in log.getvalue().splitlines()]
['fig3:   0% 0/4', 'fig3:  50% 2/4', 'fig3: 100% 4/4']
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress"]

#: the line written to a file (no bar: block characters only clutter a log)
_TAIL = " {n_fmt}/{total_fmt} [{elapsed}<{remaining}, {rate_noinv_fmt}{postfix}]"
_LINE = "{desc}: {percentage:3.0f}%" + _TAIL
#: the bar drawn on a terminal
_BAR = "{desc}: {percentage:3.0f}%|{bar}|" + _TAIL
#: seconds between two redraws of the terminal bar
_REDRAW_S = 0.2


def _postfix(values) -> str:
    return ", ".join(
        f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()
    )


class Progress:
    """Progress of ``total`` units of work, written to ``stream`` (stderr by default).

    Parameters
    ----------
    total : int
        Units of work (steps, runs); nothing is shown when it is 0.
    label : str
        Shown first on each line (the map name, ``"sweep"``).
    unit : str, optional
        Name of a unit, plural, for the rate (``"steps"`` gives ``12.5 steps/s``).
    enabled : bool, optional
        False shows nothing (``--quiet``).
    stream : file-like, optional
        Where to write; a terminal (``isatty()`` true) gets the tqdm bar,
        anything else plain lines.
    every_percent, every_s : float, optional
        Plain lines only: a line when the work passes the next multiple of
        ``every_percent`` % or ``every_s`` seconds after the last line, and a
        last one at :meth:`close`.

    Notes
    -----
    The rate and the time left come from tqdm (an exponential moving average
    on the terminal, the mean rate so far in the plain lines).  An error writing
    to the stream (a closed pipe, a full disk) switches the display off: a
    progress display never stops the work it shows.
    """

    def __init__(self, total, *, label="run", unit="steps", enabled=True, stream=None,
                 every_percent=10.0, every_s=10.0):
        self.total = int(total)
        self.label = str(label)
        self.unit = " " + str(unit)
        self.enabled = bool(enabled) and self.total > 0
        self.stream = stream if stream is not None else sys.stderr
        self.every_percent = float(every_percent)
        self.every_s = float(every_s)
        self.n = 0
        self.values = {}
        self._t0 = time.monotonic()
        self._last = -math.inf
        self._shown = None  # (n, values) of the last line written
        self._bucket = -1  # last every_percent bucket a plain line was written for
        self._bar = None
        self.tty = False
        if not self.enabled:
            return
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=self.label, unit=self.unit, file=self.stream,
                             bar_format=_BAR, mininterval=0.0, miniters=1, dynamic_ncols=True,
                             leave=True)

    # ------------------------------------------------------------------ updating
    def update(self, n, *, force=False, **values):
        """``n`` units done so far; ``values`` (e.g. ``J=...``, ``failed=...``) shown after."""
        self.n = n
        self.values = values
        if not self.enabled:
            return
        now = time.monotonic()
        try:
            if self.tty:
                if force or now - self._last >= _REDRAW_S:
                    self._last = now
                    self._bar.set_postfix_str(_postfix(values), refresh=False)
                    self._bar.update(n - self._bar.n)
            else:
                self._line(n, values, now, force)
        except (OSError, ValueError):  # a closed pipe or file: stop showing, keep working
            self.enabled = False
            if self._bar is not None:
                self._bar.disable = True  # and tqdm must not write at close or exit either

    def _line(self, n, values, now, force):
        bucket = math.floor(100.0 * n / self.total / self.every_percent + 1e-9)
        due = force or bucket > self._bucket or now - self._last >= self.every_s
        if not due or self._shown == (n, values):
            return
        from tqdm import tqdm

        text = tqdm.format_meter(n, self.total, now - self._t0, prefix=self.label, unit=self.unit,
                                 postfix=_postfix(values), bar_format=_LINE)
        self.stream.write(text + "\n")
        self.stream.flush()
        self._last, self._shown, self._bucket = now, (n, dict(values)), max(bucket, self._bucket)

    def close(self, n=None, **values):
        """Show the final state (``n`` and ``values`` default to the last update's) and end."""
        if n is not None:
            self.n = n
        if values:
            self.values = values
        if not self.enabled:
            return
        self.update(self.n, force=True, **self.values)
        if self._bar is not None:
            try:
                self._bar.close()
            except (OSError, ValueError):
                pass
        self.enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

"""The progress display of runs and sweeps (descswarm_geo/progress.py)."""

import io
import re

import pytest
import yaml
from test_cli import QUICK

import descswarm_geo.progress as progress_mod
from descswarm_geo.cli import main
from descswarm_geo.progress import Progress

LINE = re.compile(r"^(\S+): +(\d+)% (\d+)/(\d+) \[\d\d:\d\d<[^,]+, +[\d.?]+ (\w+)/s")


class _Terminal(io.StringIO):
    def isatty(self):
        return True


class _Clock:
    """A stand-in for ``time.monotonic`` that the test moves on."""

    def __init__(self):
        self.now = 1000.0

    def monotonic(self):
        return self.now


def _counts(text, unit="steps"):
    counts = []
    for line in text.splitlines():
        m = LINE.match(line)
        assert m, f"not a progress line: {line!r}"
        assert m.group(5) == unit
        counts.append(int(m.group(3)))
    return counts


def test_plain_lines_off_a_terminal_every_ten_percent():
    log = io.StringIO()
    bar = Progress(40, label="fig3", stream=log)
    for k in range(41):
        bar.update(k, J=100.0 / (k + 1))
    bar.close()
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    assert _counts(text) == list(range(0, 41, 4))  # one line at 0 and at each 10 %
    assert "J=" in text.splitlines()[-1]


def test_plain_lines_also_every_ten_seconds(monkeypatch):
    """A slow run with few steps still writes a line at least every ~10 s, never one twice."""
    clock = _Clock()
    monkeypatch.setattr(progress_mod, "time", clock)
    log = io.StringIO()
    bar = Progress(1000, label="slow", stream=log)
    bar.update(0)
    for k in (1, 2, 3):
        clock.now += 4.0  # 4 s per step: a line at step 3 (12 s after the first)
        bar.update(k)
    clock.now += 11.0
    bar.update(3)  # no progress since the last line: nothing new to say
    bar.close()
    assert _counts(log.getvalue()) == [0, 3]


def test_terminal_gets_the_tqdm_bar_with_rate_and_eta():
    tty = _Terminal()
    bar = Progress(5, label="fig3", stream=tty)
    for k in range(6):
        bar.update(k, force=True, J=1.5)
    bar.close()
    text = tty.getvalue()
    assert "\r" in text and text.endswith("\n")
    last = text.rstrip("\n").split("\r")[-1]
    assert "5/5" in last and "steps/s" in last and "<" in last and "J=1.5" in last


def test_quiet_and_empty_work_show_nothing():
    log = io.StringIO()
    for bar in (Progress(10, stream=log, enabled=False), Progress(0, stream=log)):
        bar.update(5)
        bar.close()
    assert log.getvalue() == ""


@pytest.mark.parametrize("stream", [io.StringIO, _Terminal])
def test_a_closed_stream_switches_the_display_off(stream):
    log = stream()
    bar = Progress(10, stream=log)
    bar.update(1, force=True)
    log.close()
    bar.update(5, force=True)  # ValueError on a closed file: no exception, no display
    bar.close()
    assert not bar.enabled


def test_sweep_bar_is_the_same_display():
    from descswarm_geo.sweep.driver import _Bar

    log = io.StringIO()
    bar = _Bar(3, stream=log)
    bar.update(1, 0)
    bar.update(3, 1)
    bar.close()
    text = log.getvalue()
    assert _counts(text, unit="runs") == [1, 3] and "failed=1" in text and "\r" not in text


@pytest.mark.parametrize("quiet", [False, True])
def test_run_log_has_separate_step_lines(tmp_path, capsys, quiet):
    """``descswarm run`` with stderr in a file: whole lines with step counts, no '\\r'."""
    p = tmp_path / "quick.yaml"
    p.write_text(yaml.safe_dump(QUICK))
    argv = ["run", str(p), "--out", str(tmp_path / "r"), "--no-plots", "--steps", "5"]
    assert main(argv + ["--quiet"] * quiet) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    counts = [int(m.group(3)) for m in map(LINE.match, err.splitlines()) if m]
    assert counts == ([] if quiet else [0, 1, 2, 3, 4, 5])

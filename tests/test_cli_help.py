"""The descswarm command's help (every option documented) and its quiet end on a closed pipe."""

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from descswarm_geo.cli import EXIT_PIPE, build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _parsers(parser, name="descswarm"):
    """(name, parser) of the command and of every sub-command, recursively."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_option_has_help():
    """Fails when someone adds an option (or a positional argument) without help text."""
    seen = 0
    for name, parser in _parsers(build_parser()):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                continue
            what = f"{name}: {'/'.join(action.option_strings) or action.dest}"
            assert action.help and action.help != argparse.SUPPRESS, f"{what} has no help"
            assert action.help.strip(), what
            seen += 1
    assert seen > 40


def test_every_help_ends_with_an_example_and_the_exit_codes():
    commands = [name for name, _ in _parsers(build_parser())]
    assert {"descswarm run", "descswarm sweep", "descswarm info", "descswarm plot"} <= set(commands)
    for name, parser in _parsers(build_parser()):
        text = parser.format_help()
        tail = text[text.index("\nexample"):]  # the example comes after the options
        assert "\n  descswarm " in tail, name
        codes = tail[tail.index("exit codes:"):]
        for code in ("0", "1", "2", "3", "130", "143", "141"):
            assert f"\n  {code} " in codes, (name, code)


class _ClosedPipe:
    """stdout whose reader has gone: every write and flush fails as a closed pipe does."""

    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")

    def flush(self):
        raise BrokenPipeError(32, "Broken pipe")


@pytest.mark.parametrize("argv", [["schema"], ["--help"], ["sweep", "--help"]])
def test_output_into_a_closed_pipe_is_quiet(monkeypatch, capsys, argv):
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(argv) == EXIT_PIPE
    assert capsys.readouterr().err == ""


def test_a_closed_pipe_ends_the_process_quietly():
    """``descswarm schema | head -1`` for real: the reader is gone before the first write,
    and the process ends with 141 and nothing on stderr (no BrokenPipeError at exit either)."""
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    code = "import sys; from descswarm_geo.cli import main; sys.exit(main(['schema']))"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ, "PYTHONPATH": path})
    proc.stdout.close()  # long before the child writes: its first write meets a closed pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == EXIT_PIPE
    assert err == ""

"""The descswarm command's help (every option documented) and its quiet end on a closed pipe."""

import argparse
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from test_cli import QUICK

from descswarm_geo.cli import EXIT_PIPE, build_parser, main
from descswarm_geo.descriptors import Gaussian
from descswarm_geo.mapfile import apply_overrides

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


def test_info_estimates_the_window_cells_of_a_step(tmp_path, capsys):
    """Sum over the agents of pi rho^2 / dV (at most G): four times the cells at half h."""
    # one Gaussian and one sigmoid (rho = range + ln(k / 1e-10) / k)
    two = apply_overrides(QUICK, {"agents": [
        {"position": [5, 5], "descriptor": {"type": "gaussian", "sigma": 0.5}},
        {"position": [17, 2], "descriptor": {"type": "sigmoid", "range": 0.5, "steepness": 8.0}},
    ]})
    found = []
    for h in (0.5, 0.25):
        p = tmp_path / f"m{h}.yaml"
        p.write_text(yaml.safe_dump(apply_overrides(two, {"domain.resolution": h})))
        assert main(["info", str(p), "--json"]) == 0
        info = json.loads(capsys.readouterr().out)
        rho = (Gaussian(sigma=0.5).support_radius(1e-10), 0.5 + math.log(8.0 / 1e-10) / 8.0)
        expected = sum(min(info["cells"], math.pi * r * r / h**2) for r in rho)
        assert info["window_cells_per_step"] == pytest.approx(expected, abs=1)
        found.append(info["window_cells_per_step"])
    assert found[1] == pytest.approx(4 * found[0], abs=4)

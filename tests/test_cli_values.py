"""CLI values: every numeric or structured option is checked by its argparse type
(exit 2, the message names the option, no traceback)."""

import pytest
import yaml
from test_mapfile import BASE

from descswarm_geo.cli import main
from descswarm_geo.errors import ConfigError
from descswarm_geo.sweep.plan import MAX_RUNS, parse_seeds, parse_values, plan


@pytest.fixture
def map_file(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(BASE))
    return p


def refused(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "Traceback" not in err
    return err


@pytest.mark.parametrize("option, value", [
    ("--seed", "-1"), ("--seed", "x"), ("--seed", str(2**64)), ("--seed", "1.5"),
    ("--steps", "-5"), ("--steps", "1e9"), ("--steps", str(10**12)),
])
def test_run_options(map_file, tmp_path, capsys, option, value):
    err = refused(["run", map_file, "--out", tmp_path / "o", f"{option}={value}"], capsys)
    assert f"argument {option}" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("option, value, says", [
    ("--seeds", "0..100000000000", f"more than the {MAX_RUNS:,} runs"),
    ("--seeds", "-3..2", "must be in"),
    ("--seeds", "5..1", "runs backwards"),
    ("--seeds", str(2**70), "must be in"),
    ("--seeds", "a,b", "expected"),
    ("--scheduler", "notaurl!!", "scheduler address"),
    ("--scheduler", "tcp://host", "scheduler address"),
    ("--scheduler", "tcp://host:99999", "scheduler address"),
    ("--scheduler", "http://x y:1", "scheduler address"),
    ("--workers", "0", "must be an integer"),
    ("--workers", "-2", "must be an integer"),
    ("--steps", "-1", "must be an integer"),
])
def test_sweep_options(map_file, tmp_path, capsys, option, value, says):
    argv = ["sweep", map_file, "--out", tmp_path / "sw", f"{option}={value}"]
    if option == "--seeds":  # checked by the planner (sweep.plan.parse_seeds), before any run
        assert main([str(a) for a in argv]) == 2
        err = capsys.readouterr().err
        assert "seeds" in err and says in err and "Traceback" not in err
    else:
        err = refused(argv, capsys)
        assert f"argument {option}" in err and says in err
    assert not (tmp_path / "sw").exists()


def test_scheduler_accepts_an_address_or_a_file(tmp_path):
    from descswarm_geo.cli import _scheduler

    assert _scheduler("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert _scheduler("tls://sched.example.org:8786") == "tls://sched.example.org:8786"
    f = tmp_path / "scheduler.json"
    f.write_text("{}")
    assert _scheduler(str(f)) == str(f)


@pytest.mark.parametrize(
    "option, value, key",
    [
        ("--coverage-every", "-1", "coverage_every"),
        ("--path-every", "-3", "path_every"),
        ("--coverage-scale", "0", "coverage_scale"),
        ("--coverage-scale", "nan", "coverage_scale"),
        ("--coverage-scale", "inf", "coverage_scale"),
        ("--epoch", "-1", "epoch"),
        ("--epoch", "1e9999999999999", "epoch"),
        ("--epoch", "soon", "epoch"),
        ("--epoch", "nan", "epoch"),
    ],
)
def test_export_options(tmp_path, capsys, option, value, key):
    """export checks these itself (exit 2, the message names the option), before reading the run."""
    assert main(["export", str(tmp_path), "--out", str(tmp_path / "bag"), f"{option}={value}"]) == 2
    err = capsys.readouterr().err
    assert f"{key}: expected" in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["-5", "0", "x"])
def test_bench_steps(tmp_path, capsys, value):
    err = refused(["bench", f"--steps={value}", "--out", tmp_path / "b.json"], capsys)
    assert "argument --steps" in err


def test_sweep_run_count_is_capped(map_file):
    with pytest.raises(ConfigError, match="more than the limit"):
        plan(map_file, ["controller.beta=1:2:1001", "simulation.dt=0.01:0.02:1001"], "0..1")
    with pytest.raises(ConfigError, match="N is more than"):
        parse_values(f"0:1:{MAX_RUNS + 1}", key="controller.beta")
    with pytest.raises(ConfigError, match="more than the"):
        parse_seeds(f"0..{MAX_RUNS}")
    assert len(parse_seeds(f"1..{MAX_RUNS}")) == MAX_RUNS

"""Numeric domains: every numeric map key has a range where the maths stays finite
(descswarm_geo.limits), enforced by the spec with the key path; the runner stops with a
DivergenceError before an overflowing step reaches a library call."""

import numpy as np
import pytest
import yaml
from test_mapfile import BASE

from descswarm_geo import limits
from descswarm_geo.cli import main
from descswarm_geo.errors import DivergenceError, MapError
from descswarm_geo.formats.movingai import read_movingai
from descswarm_geo.formats.ros import read_ros_map
from descswarm_geo.mapfile import apply_overrides, load_map
from descswarm_geo.spec import validate

GAUSS = "agents[0].descriptor"
SIGMOID = "agents[2].descriptor"
FOV = "agents[1].descriptor"

# (key path, a value just inside, values outside the domain)
DOMAINS = [
    (f"{GAUSS}.sigma", 1e-9, [1e-300, 0.0, -1.0, 1e300]),
    (f"{GAUSS}.peak", 1e12, [1e-300, 1e300]),
    (f"{SIGMOID}.range", 1e9, [1e-300, 1e300]),
    (f"{SIGMOID}.steepness", 1e12, [1e-300, 1e300]),
    (f"{FOV}.angular_steepness", 1e-12, [1e-300, 1e300]),
    ("controller.beta", 1e12, [1e-300, 1e300]),
    ("controller.obstacle.M", 1e12, [1e300]),
    ("controller.obstacle.R", 1e9, [1e300]),
    ("controller.collision.omega", 1e12, [1e300]),
    ("controller.collision.M", 1e12, [1e300]),
    ("controller.collision.d", 1e9, [1e300]),
    ("controller.collision.alpha", 1e12, [1e300, 1e-300]),
    ("controller.weight.floor", 1e12, [1e300]),
    ("simulation.dt", 1e-9, [1e-300, 1e300]),
    ("simulation.max_speed", 1e9, [1e-300, 1e300]),
    ("simulation.stop_when.speed_below", 1e-9, [1e-300, 1e300]),
    ("simulation.steps", 10, [10**10, 10**400]),
    ("simulation.stop_when.patience", 5, [10**10]),
    ("sensing.threshold", 0.5, [1e-300, 1e300]),
    ("domain.resolution", 0.5, [1e-300, 1e300]),
    ("domain.importance", 1e12, [1e300]),
    ("task.decay", 1e12, [1e300]),
    ("task.demand[0].value", 1e12, [1e300]),
    ("agents[2].random.count", 4, [10**10]),
    ("agents[2].random.seed", 2**63 - 1, [2**63, 10**30]),
    ("seed", 0, [2**64]),
    ("agents[0].position", [1, 5], [[1e300, 5], [1, -1e10]]),
]


@pytest.mark.parametrize("path, good, bads", DOMAINS, ids=[d[0] for d in DOMAINS])
def test_each_parameter_has_a_finite_domain(path, good, bads):
    validate(apply_overrides(BASE, {path: good}), file="maps/x.yaml")
    for bad in bads:
        with pytest.raises(MapError) as info:
            validate(apply_overrides(BASE, {path: bad}), file="maps/x.yaml")
        msg = str(info.value)
        assert msg.startswith(f"maps/x.yaml: {path}"), msg
        assert "must be" in msg, msg


def test_messages_state_the_range():
    with pytest.raises(MapError) as info:
        validate(apply_overrides(BASE, {f"{GAUSS}.sigma": 1e-300}), file="maps/x.yaml")
    assert f"must be >= {limits.MIN_LENGTH:g}, got 1e-300" in str(info.value)
    with pytest.raises(MapError) as info:
        validate(apply_overrides(BASE, {"controller.beta": 1e300}), file="maps/x.yaml")
    assert f"must be <= {limits.MAX_GAIN:g}, got 1e+300" in str(info.value)


def test_sigma_1e_300_at_the_cli_is_exit_2(tmp_path, capsys):
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(apply_overrides(BASE, {f"{GAUSS}.sigma": 1e-300})))
    assert main(["run", str(p), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"m.yaml: {GAUSS}.sigma: must be >=" in err and "Traceback" not in err


def test_ros_resolution_and_origin_ranges_name_the_file(tmp_path):
    for key, value in [("resolution", "1.0e+300"), ("resolution", "1.0e-300"),
                       ("origin", "[1.0e+300, 0, 0]"), ("resolution", str(10**400))]:
        body = {"image": "m.pgm", "resolution": "0.1", "origin": "[0, 0, 0]", "negate": "0",
                "occupied_thresh": "0.65", "free_thresh": "0.196", key: value}
        p = tmp_path / "ros.yaml"
        p.write_text("".join(f"{k}: {v}\n" for k, v in body.items()))
        with pytest.raises(MapError) as info:
            read_ros_map(p)
        assert str(info.value).startswith(f"{p}: {key}"), str(info.value)


def test_movingai_cell_size_range_names_the_key(tmp_path):
    m = tmp_path / "r.map"
    m.write_text("type octile\nheight 2\nwidth 2\nmap\n.@\n..\n")
    for bad in (1e-300, 1e300):
        with pytest.raises(MapError, match="cell_size: must be"):
            read_movingai(m, cell_size=bad)
    y = tmp_path / "m.yaml"
    y.write_text("version: 1\nobstacles:\n  - {movingai: r.map, cell_size: 1.0e-300}\n"
                 "agents:\n  - position: [0.5, 0.5]\n"
                 "    descriptor: {type: gaussian, sigma: 1.0}\n")
    with pytest.raises(MapError, match=r"m.yaml: obstacles\[0\].cell_size: must be >="):
        load_map(y, check_memory=False)


def _diverging(tmp_path, guard):
    raw = apply_overrides(
        BASE,
        {
            "simulation.guard": guard,
            "simulation.dt": 1e9,
            "controller.beta": 1e12,
            "simulation.steps": 5,
            "controller.obstacle": None,
            "controller.collision": None,
            "sensing.detection": False,
        },
    )
    p = tmp_path / "div.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


@pytest.mark.parametrize("guard", [False, True])
def test_an_overflowing_step_stops_the_run(tmp_path, guard):
    from descswarm_geo.simulation import Simulation

    sim = Simulation(load_map(_diverging(tmp_path, guard), check_memory=False))
    with np.errstate(all="raise"), pytest.raises(DivergenceError, match="diverged") as info:
        sim.run(progress=False)
    result = info.value.result
    assert result is not None and result.metrics["stopped"] == "diverged"
    assert np.isfinite(result.p).all() and np.all(np.abs(result.p) <= limits.MAX_REACH)


def test_divergence_at_the_cli_saves_and_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(_diverging(tmp_path, False)), "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "diverged" in err and "Traceback" not in err
    with np.load(out / "trajectory.npz") as data:
        assert np.isfinite(data["p"]).all()

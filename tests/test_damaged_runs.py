"""Damaged run and sweep directories: ``plot``, ``export`` and ``sweep-report`` exit 2 naming
the file.

Each case asserts the exit code, that the message names the damaged file and
what is wrong with it, that no traceback is printed, that none of the file's
content is echoed, and that nothing is written (docs/outputs.md, "Output safety").
"""

import os
import re
import shutil
import stat
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_cli import QUICK

from descswarm_geo.cli import main
from descswarm_geo.rundir import run_mission, save_run

SECRET = "s3cr3t-c0ntent"  # put in damaged files; must never appear in a message


def _tree(root):
    out = {}
    for p in sorted(Path(root).rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(root))] = (stat.S_IFMT(st.st_mode), st.st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    (d / "quick.yaml").write_text(yaml.safe_dump(QUICK))
    save_run(run_mission(d / "quick.yaml"), d / "run", plots=False)
    return d / "run"


def _npz_truncated(p):
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 3])


def _npz_text(p):
    p.write_text(f"not an archive {SECRET}\n")


def _npz_pickled(p):
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["p"] = np.array([{"x": SECRET}], dtype=object)
    np.savez(p.with_suffix(".tmp.npz"), **arrays)
    p.with_suffix(".tmp.npz").replace(p)


def _npz_single_npy(p):
    with open(p, "wb") as fh:
        np.save(fh, np.zeros(3))


def _npz_no_p(p):
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files if k != "p"}
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)


def _npz_bad_shape(p):
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["p"] = arrays["p"][:, :, :2]
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)


def _npz_bad_crc(p):
    with np.load(p) as data:
        arrays = {k: data[k] for k in data.files}
    with open(p, "wb") as fh:
        np.savez(fh, **arrays)  # stored, not deflated: flip a byte of the data of p
    with zipfile.ZipFile(p) as z:
        info = z.getinfo("p.npy")
    raw = bytearray(p.read_bytes())
    raw[info.header_offset + 30 + len(info.filename) + 200] ^= 0xFF
    p.write_bytes(bytes(raw))


def _fifo(p):
    p.unlink()
    os.mkfifo(p)


def _json_invalid(p):
    p.write_text('{"J_final": ' + SECRET + "}\n")


def _json_latin1(p):
    p.write_bytes(b'{"name": "\xe9t\xe9 ' + SECRET.encode() + b'"}')


def _json_list(p):
    p.write_text(f'["{SECRET}"]')


def _yaml_tagged(p):
    p.write_text(f"!!python/object/apply:os.system ['echo {SECRET}']\n")


def _yaml_invalid(p):
    p.write_text(f"domain: [unclosed {SECRET}\n")


def _yaml_list(p):
    p.write_text(f"- {SECRET}\n")


def _yaml_duplicate(p):
    p.write_text(f"domain: {SECRET}\ndomain: 2\n")


def _yaml_laughs(p):
    lines = [f"l0: &l0 [{', '.join([SECRET] * 10)}]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 8)]
    p.write_text("\n".join(lines) + "\n")


DAMAGE = {
    ("trajectory.npz", "truncated"): (_npz_truncated, "cannot be read (not a whole .npz archive"),
    ("trajectory.npz", "text"): (_npz_text, "cannot be read (not a .npz archive of plain arrays"),
    ("trajectory.npz", "pickled"): (
        _npz_pickled,
        "cannot be read (not a .npz archive of plain arrays",
    ),
    ("trajectory.npz", "npy"): (_npz_single_npy, "cannot be read (a single .npy array"),
    ("trajectory.npz", "no p"): (_npz_no_p, "expected arrays t and p"),
    ("trajectory.npz", "shape"): (_npz_bad_shape, "p: expected shape (T, N, 3 or 4)"),
    ("trajectory.npz", "crc"): (_npz_bad_crc, "cannot be read (not a whole .npz archive"),
    ("trajectory.npz", "fifo"): (_fifo, "cannot be read (not a regular file)"),
    ("metrics.json", "invalid"): (_json_invalid, "cannot be read (not valid JSON: Expecting value"),
    ("metrics.json", "latin-1"): (_json_latin1, "cannot be read (not UTF-8 text"),
    ("metrics.json", "list"): (
        _json_list,
        "cannot be read (expected a mapping at the top, got list)",
    ),
    ("metrics.json", "fifo"): (_fifo, "cannot be read (not a regular file)"),
    ("resolved.yaml", "tagged"): (
        _yaml_tagged,
        ("cannot be read (a YAML tag or construct the safe loader refuses at line 1"),
    ),
    ("resolved.yaml", "invalid"): (_yaml_invalid, "cannot be read (not valid YAML at line 2"),
    ("resolved.yaml", "list"): (_yaml_list, "cannot be read (expected a mapping at the top"),
    ("known.json", "invalid"): (_json_invalid, "cannot be read (not valid JSON: Expecting value"),
    ("known.json", "string"): (
        lambda p: p.write_text(f'"{SECRET}"'),
        "cannot be read (expected a mapping or a list at the top, got str)",
    ),
}


def _damaged(good_run, tmp_path, name, how):
    d = tmp_path / "run"
    shutil.copytree(good_run, d)
    DAMAGE[name, how][0](d / name)
    return d


def _check(capsys, path, expected):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.startswith(f"descswarm: error: {path}: ") and expected in err, err
    assert SECRET not in err and "echo" not in err
    assert err.count("\n") == 1  # one line


@pytest.mark.parametrize(("name", "how"), list(DAMAGE), ids=[f"{n}-{h}" for n, h in DAMAGE])
def test_plot_names_the_damaged_file(good_run, tmp_path, capsys, name, how):
    d = _damaged(good_run, tmp_path, name, how)
    before = _tree(tmp_path)
    assert main(["plot", str(d)]) == 2
    _check(capsys, d / name, DAMAGE[name, how][1])
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(("name", "how"), list(DAMAGE), ids=[f"{n}-{h}" for n, h in DAMAGE])
def test_export_names_the_damaged_file(good_run, tmp_path, capsys, name, how):
    pytest.importorskip("rosbags")
    d = _damaged(good_run, tmp_path, name, how)
    before = _tree(tmp_path)
    assert main(["export", str(d), "--out", str(tmp_path / "bag")]) == 2
    _check(capsys, d / name, DAMAGE[name, how][1])
    assert _tree(tmp_path) == before


def test_plot_refuses_arrays_that_do_not_fit_the_map(good_run, tmp_path, capsys):
    d = tmp_path / "run"
    shutil.copytree(good_run, d)
    with np.load(d / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["p"] = arrays["p"][:, :1]
    with open(d / "trajectory.npz", "wb") as fh:
        np.savez(fh, **arrays)
    before = _tree(tmp_path)
    assert main(["plot", str(d)]) == 2
    _check(capsys, d / "trajectory.npz", "p: expected (T, ")
    assert _tree(tmp_path) == before


# ------------------------------------------------------------------ sweep directories
@pytest.fixture
def sweep_dir(tmp_path):
    d = tmp_path / "sweep"
    d.mkdir()
    return d


def test_sweep_report_names_a_corrupt_parquet(sweep_dir, capsys):
    pytest.importorskip("pyarrow")
    (sweep_dir / "results.parquet").write_bytes(b"PAR1" + SECRET.encode() * 10 + b"PAR1")
    before = _tree(sweep_dir.parent)
    assert main(["sweep-report", str(sweep_dir)]) == 2
    _check(capsys, sweep_dir / "results.parquet", "cannot be read (not a valid Parquet file")
    assert _tree(sweep_dir.parent) == before


def test_sweep_report_names_a_truncated_parquet(sweep_dir, capsys):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    pq.write_table(
        pa.table({"id": ["a", "b"], "status": ["ok", "ok"], "J_final": [1.0, 2.0]}),
        sweep_dir / "results.parquet",
    )
    data = (sweep_dir / "results.parquet").read_bytes()
    (sweep_dir / "results.parquet").write_bytes(data[: len(data) - 20])
    before = _tree(sweep_dir.parent)
    assert main(["sweep-report", str(sweep_dir)]) == 2
    _check(capsys, sweep_dir / "results.parquet", "cannot be read (not a valid Parquet file")
    assert _tree(sweep_dir.parent) == before


def test_sweep_report_names_results_without_the_sweep_columns(sweep_dir, capsys):
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"x": [1, 2]}), sweep_dir / "results.parquet")
    before = _tree(sweep_dir.parent)
    assert main(["sweep-report", str(sweep_dir)]) == 2
    _check(capsys, sweep_dir / "results.parquet", "expected the columns id and status")
    assert _tree(sweep_dir.parent) == before


def test_sweep_report_refuses_a_fifo(sweep_dir, capsys):
    pytest.importorskip("pyarrow")
    os.mkfifo(sweep_dir / "results.parquet")
    assert main(["sweep-report", str(sweep_dir)]) == 2
    _check(capsys, sweep_dir / "results.parquet", "cannot be read (not a regular file)")


def test_sweep_resume_names_a_corrupt_parquet(sweep_dir, tmp_path, capsys):
    pytest.importorskip("pyarrow")
    (tmp_path / "quick.yaml").write_text(yaml.safe_dump(QUICK))
    (sweep_dir / "results.parquet").write_bytes(b"garbage " + SECRET.encode())
    assert main(["sweep", str(tmp_path / "quick.yaml"), "--out", str(sweep_dir), "--quiet"]) == 2
    _check(capsys, sweep_dir / "results.parquet", "cannot read the results of an earlier sweep")
    assert (sweep_dir / "results.parquet").read_bytes() == b"garbage " + SECRET.encode()


@pytest.mark.parametrize(("damage", "message"), [
    (_yaml_duplicate, "domain: duplicate key (line 2)"),
    (_yaml_laughs, "expands to more than 1,000,000 nodes"),
])
def test_load_run_reads_resolved_yaml_within_the_map_limits(good_run, tmp_path, damage, message):
    """``load_run`` parses resolved.yaml itself (``Run.resolved``), with the map's bounded loader:
    a duplicate key or an alias bomb is refused there, not only when the map is rebuilt."""
    from descswarm_geo.errors import MapError
    from descswarm_geo.rundir import load_run

    d = tmp_path / "run"
    shutil.copytree(good_run, d)
    damage(d / "resolved.yaml")
    with pytest.raises(MapError, match=re.escape(message)) as info:
        load_run(d)
    assert str(info.value).startswith(str(d / "resolved.yaml")) and SECRET not in str(info.value)

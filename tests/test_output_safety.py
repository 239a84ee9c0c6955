"""Output safety of ``descswarm run`` and ``schema``: where a run may write, and what it may
replace.

Each case asserts the exit code, that the message names the option and the
path, that no traceback is printed and that nothing is written outside the
output directory (docs/outputs.md, "Output safety").
"""

import errno
import json
import os
import shutil
import stat
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_cli import QUICK

from descswarm_geo.cli import main
from descswarm_geo.errors import OutputError, WriteError
from descswarm_geo.fileio import atomic_write, write_json
from descswarm_geo.rundir import RUN_FILES, check_run_dir, load_run, run_slug


def _tree(root):
    """Every path under ``root`` with its kind and size (a snapshot to compare)."""
    out = {}
    for p in sorted(Path(root).rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(root))] = (
            stat.S_IFMT(st.st_mode),
            st.st_size if stat.S_ISREG(st.st_mode) else 0,
        )
    return out


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working directory with a quick map; the test runs inside it."""
    d = tmp_path / "work"
    d.mkdir()
    (d / "quick.yaml").write_text(yaml.safe_dump(QUICK))
    monkeypatch.chdir(d)
    return d


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if the simulation starts: the output must be checked before."""
    from descswarm_geo.simulation import Simulation

    def run(self, *a, **k):
        raise AssertionError("the simulation ran although its output could not be saved")

    monkeypatch.setattr(Simulation, "run", run)


def _refused(capsys, *needles):
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for n in needles:
        assert str(n) in err, (n, err)
    return err


# ------------------------------------------------------------------ --out checked first
def test_out_that_is_a_file_is_refused_before_the_run(work, no_simulation, capsys):
    (work / "taken").write_text("mine\n")
    before = _tree(work.parent)
    assert main(["run", "quick.yaml", "--out", "taken", "--quiet"]) == 2
    _refused(capsys, "--out: taken: expected a directory, got a file")
    assert _tree(work.parent) == before and (work / "taken").read_text() == "mine\n"


def test_out_under_a_file_is_refused_before_the_run(work, no_simulation, capsys):
    (work / "taken").write_text("mine\n")
    before = _tree(work.parent)
    assert main(["run", "quick.yaml", "--out", "taken/sub/run", "--quiet"]) == 2
    _refused(capsys, "--out: taken/sub/run:", "a parent is a file")
    assert _tree(work.parent) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through permission bits")
def test_unwritable_out_is_refused_before_the_run(work, no_simulation, capsys):
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["run", "quick.yaml", "--out", "ro/run", "--quiet"]) == 2
        _refused(capsys, "--out: ro/run")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_read_only_out_is_refused_before_the_run(work, no_simulation, capsys, tmp_path):
    """A read-only mount (root included): needs mount rights, else skipped."""
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
        check=False,
        capture_output=True,
    ).returncode:
        pytest.skip("cannot mount a read-only tmpfs here")
    try:
        assert main(["run", "quick.yaml", "--out", str(ro), "--quiet"]) == 2
        _refused(capsys, f"--out: {ro}: cannot write there (Read-only file system)")
    finally:
        subprocess.run(["umount", str(ro)], check=True)


# ------------------------------------------------------------------ the default directory
@pytest.mark.parametrize(
    "name",
    [
        "../../escape",
        "/tmp/abs-" + uuid.uuid4().hex,
        "nul\x00name",
        "..",
        "a/../../b",
        "\u00e9t\u00e9 \u2603",
    ],
)
def test_default_directory_is_a_slug_under_runs(work, capsys, name):
    doc = dict(QUICK, name=name)
    (work / "hostile.yaml").write_text(yaml.safe_dump(doc))
    outside = _tree(work.parent)
    assert main(["run", "hostile.yaml", "--quiet", "--no-plots"]) == 0
    _refused(capsys)
    runs = list((work / "runs").iterdir())
    assert len(runs) == 1 and runs[0].name.startswith(run_slug(name) + "-")
    assert (runs[0] / "trajectory.npz").is_file()
    after = {k: v for k, v in _tree(work.parent).items() if not k.startswith("work/runs")}
    assert after == outside  # nothing written beside runs/
    if name.startswith("/tmp/"):
        assert not os.path.lexists(name + "-" + runs[0].name.rsplit("-", 2)[-2])
        assert not list(Path("/tmp").glob(Path(name).name + "*"))


def test_slugs_are_plain_names():
    for name in [
        "../../x",
        "/etc/passwd",
        "a\x00b",
        "..",
        ".hidden",
        "-rf",
        "x" * 300,
        "",
        "\u2603",
    ]:
        s = run_slug(name)
        assert s and len(s) <= 64 and "/" not in s and "\x00" not in s
        assert not s.startswith((".", "-")) and s not in (".", "..")
        assert all(c.isascii() and (c.isalnum() or c in "._-") for c in s)


# ------------------------------------------------------------------ only regular files are replaced
def test_schema_out_over_a_device_node_is_refused(tmp_path, capsys):
    dev = tmp_path / "null"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except (PermissionError, OSError):
        pytest.skip("cannot make a device node here")
    assert main(["schema", "--out", str(dev)]) == 2
    _refused(capsys, f"--out: {dev}: expected a regular file or a new name, got a character device")
    assert stat.S_ISCHR(os.lstat(dev).st_mode) and sorted(p.name for p in tmp_path.iterdir()) == [
        "null"
    ]


@pytest.mark.parametrize("kind", ["fifo", "directory", "symlink to fifo", "symlink to directory"])
def test_atomic_write_never_replaces_a_non_regular_file(tmp_path, kind):
    target = tmp_path / "target"
    real = tmp_path / "real"
    make = os.mkfifo if "fifo" in kind else os.mkdir
    if kind.startswith("symlink"):
        make(real)
        target.symlink_to(real)
    else:
        make(target)
    before = _tree(tmp_path)
    with (
        pytest.raises(OutputError, match=r"target: expected a regular file or a new name, got a"),
        atomic_write(target, "w") as fh,
    ):
        fh.write("x")
    assert _tree(tmp_path) == before


def test_schema_out_over_a_fifo_is_refused(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert main(["schema", "--out", str(fifo)]) == 2
    _refused(capsys, f"--out: {fifo}: expected a regular file or a new name, got a FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_symlink_to_a_regular_file_is_replaced_by_the_file(tmp_path):
    real = tmp_path / "real.json"
    real.write_text("{}")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    write_json(link, {"a": 1})
    assert not link.is_symlink() and json.loads(link.read_text()) == {"a": 1}
    assert real.read_text() == "{}"


# ------------------------------------------------------------------ a reused --out
def _stale_run(d: Path):
    """``d`` holding every file an earlier run can write (a detection run with an animation)."""
    d.mkdir()
    for name in RUN_FILES:
        (d / name).write_bytes(b"stale " + name.encode())
    (d / "notes.txt").write_text("the user's own file\n")


def test_reused_out_is_refused_without_overwrite(work, no_simulation, capsys):
    _stale_run(work / "old")
    before = _tree(work.parent)
    assert main(["run", "quick.yaml", "--out", "old", "--quiet"]) == 2
    _refused(capsys, "--out: old: holds a run already", "known.json", "mission.gif", "--overwrite")
    assert _tree(work.parent) == before


def test_overwrite_removes_every_file_of_the_earlier_run(work, capsys):
    _stale_run(work / "old")
    outside = {k: v for k, v in _tree(work.parent).items() if not k.startswith("work/old")}
    assert main(["run", "quick.yaml", "--out", "old", "--quiet", "--no-plots", "--overwrite"]) == 0
    _refused(capsys)
    names = sorted(p.name for p in (work / "old").iterdir())
    assert names == ["metrics.json", "notes.txt", "resolved.yaml", "trajectory.npz"]
    assert (work / "old" / "notes.txt").read_text() == "the user's own file\n"
    run = load_run(work / "old")
    assert run.known is None and run.metrics["steps"] == QUICK["simulation"]["steps"]
    after = {k: v for k, v in _tree(work.parent).items() if not k.startswith("work/old")}
    assert after == outside


def test_overwrite_refuses_a_directory_under_a_run_name(tmp_path):
    out = tmp_path / "old"
    out.mkdir()
    (out / "mission.gif").mkdir()
    with pytest.raises(OutputError, match=r"mission\.gif: expected a file of an earlier run"):
        check_run_dir(out, overwrite=True)
    assert (out / "mission.gif").is_dir()


# ------------------------------------------------------------------ disk full
def _no_temporaries(d: Path):
    assert not [p.name for p in d.rglob(".*") if p.name != ".descswarm"], list(d.rglob(".*"))


@pytest.mark.parametrize("fail_at", [1, 2, 3])
def test_disk_full_is_a_clear_message_and_whole_files(work, capsys, monkeypatch, fail_at):
    """ENOSPC at the n-th file: exit 1, the message names the file, the files present load."""
    real = os.fsync
    calls = []

    def fsync(fd):
        calls.append(fd)
        if len(calls) == fail_at:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    assert main(["run", "quick.yaml", "--out", "full", "--quiet", "--no-plots"]) == 1
    err = _refused(capsys, "writing failed (No space left on device); no partial file was left")
    failed = ["trajectory.npz", "metrics.json", "resolved.yaml"][fail_at - 1]
    assert f"full/{failed}: writing failed" in err
    present = sorted(p.name for p in (work / "full").iterdir())
    assert present == sorted(["trajectory.npz", "metrics.json", "resolved.yaml"][: fail_at - 1])
    _no_temporaries(work / "full")
    monkeypatch.setattr(os, "fsync", real)
    if "trajectory.npz" in present:
        assert load_run(work / "full").arrays["p"].shape[0] == QUICK["simulation"]["steps"] + 1


def test_disk_full_keeps_the_earlier_complete_file(tmp_path, monkeypatch):
    target = tmp_path / "metrics.json"
    write_json(target, {"old": 1})

    def fsync(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(
        WriteError, match=r"metrics\.json: writing failed \(No space left on device\)"
    ):
        write_json(target, {"new": 2})
    assert json.loads(target.read_text()) == {"old": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def test_a_real_full_disk(work, capsys, tmp_path):
    """A 256 KiB tmpfs: the run's files do not fit (needs mount rights, else skipped)."""
    small = tmp_path / "small"
    small.mkdir()
    if subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(small)],
        check=False,
        capture_output=True,
    ).returncode:
        pytest.skip("cannot mount a tmpfs here")
    try:
        doc = dict(QUICK)
        doc["simulation"] = dict(QUICK["simulation"], steps=3000)
        (work / "long.yaml").write_text(yaml.safe_dump(doc))
        code = main(["run", "long.yaml", "--out", str(small / "run"), "--quiet"])
        err = capsys.readouterr().err
        assert code == 1 and "Traceback" not in err
        assert f"{small / 'run'}/" in err and "No space left on device" in err
        _no_temporaries(small)
        for p in (small / "run").iterdir():  # what is there is whole
            if p.suffix == ".npz":
                with np.load(p) as data:
                    [data[k] for k in data.files]
            elif p.suffix in (".json", ".yaml"):
                yaml.safe_load(p.read_text())
    finally:
        shutil.rmtree(small / "run", ignore_errors=True)
        subprocess.run(["umount", str(small)], check=True)

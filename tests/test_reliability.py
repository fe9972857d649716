"""Reliability around runs (issue 24): exports, sweep folders, kept runs, full disks and stdout,
hostile HDF5 files, signals during export, stale temporaries.

Every refused case checks the same five claims: the exit code (2, or 4 for a full disk, 130/143
for a signal), exactly one ``error:`` line on standard error, no traceback, nothing half-written
left behind, and nothing that existed before changed or lost (the folder is hashed before and
after, hidden files included). One short run file is made once per module (Case 1 at 2 ms, two
iterations); every hostile file is a copy of it edited with h5py, so most cases run no
simulation. The cases that need a subprocess (signals, /dev/full, a tmpfs) say so; a tmpfs needs
root and the cases are skipped where the mount is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.errors import StorageError
from ilccf_cli.storage import MANIFEST, RunLock, check_run, safe_name, stale_pid
from ilccf_cli.sweep import run_file_name, write_run_file, write_table

from .conftest import CONFIGS, short_experiment

runner = CliRunner()
ENTRY = "from ilccf_cli._entry import main; main()"


# --- the five claims ----------------------------------------------------------------------------
def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) -> SHA-256 of its bytes ("dir" for folders)."""
    out: dict[str, str] = {}
    if not folder.exists():
        return out
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            out[rel] = f"link:{os.readlink(path)}"
        elif path.is_dir():
            out[rel] = "dir"
        elif path.is_file():
            out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
        else:
            out[rel] = "special"
    return out


def one_line(stderr: str, code: int, got: int) -> str:
    """The one ``error:`` line of a refused command (and no traceback)."""
    assert got == code, stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    return lines[0]


def refused(args: list[str], watched: Path, code: int = 2, **env: str) -> str:
    """Run ``ilccf ARGS`` in-process; check the five claims on ``watched``; return the line."""
    before = snapshot(watched)
    result = runner.invoke(app, args, env=env or None)
    line = one_line(result.stderr, code, result.exit_code)
    assert snapshot(watched) == before, "a file was changed, added or lost"
    return " ".join(line.split())


def cli(*args: str, stdout: object = subprocess.PIPE, **kwargs: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", ENTRY, *args],
        stdout=stdout,  # type: ignore[arg-type]
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,  # type: ignore[arg-type]
    )


def dead_pid() -> int:
    """The pid of a process that has ended (reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.fixture(scope="module")
def run_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A complete run of 3 executions (Case 1 at 2 ms, two iterations)."""
    folder = tmp_path_factory.mktemp("reliability_run")
    exp = short_experiment(folder)
    out = folder / "run.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def long_run(run_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same run with 12 executions (copies of execution 2, renumbered): 2-digit names."""
    out = tmp_path_factory.mktemp("reliability_long") / "long.h5"
    shutil.copy(run_file, out)
    with h5py.File(out, "a") as h5:
        executions = h5["executions"]
        for j in range(3, 12):
            executions.copy(executions["2"], str(j))
            executions[str(j)].attrs["index"] = j
    return out


def copy_of(run_file: Path, folder: Path, name: str = "run.h5") -> Path:
    out = folder / name
    shutil.copy(run_file, out)
    return out


# --- hostile HDF5: report and export refuse each the same way -----------------------------------
def _replace(group: h5py.Group, name: str, **kwargs: object) -> None:
    del group[name]
    group.create_dataset(name, **kwargs)  # type: ignore[arg-type]


def _flip(file: Path) -> None:
    with h5py.File(file) as h5:
        offset = h5["executions/1/e_position"].id.get_chunk_info(0).byte_offset
    data = bytearray(file.read_bytes())
    for i in range(200):
        data[offset + 64 + i] ^= 0xFF
    file.write_bytes(bytes(data))


DEEP = "[" * 100_000 + "]" * 100_000

#: name -> (edit of the open file, or of the path; a phrase the error line must hold).
HOSTILE: dict[str, tuple[Callable[..., None], str]] = {
    "index attribute of another execution": (
        lambda h5: h5["executions/2"].attrs.__setitem__("index", 1),
        "execution 2: attribute 'index': expected 2",
    ),
    "index attribute a text": (
        lambda h5: h5["executions/1"].attrs.__setitem__("index", "1"),
        "execution 1: attribute 'index'",
    ),
    "gap in the executions": (
        lambda h5: h5["executions"].__delitem__("1"),
        "expected executions 0..2 in a row",
    ),
    "no execution": (
        lambda h5: [h5["executions"].__delitem__(n) for n in list(h5["executions"])],
        "expected at least execution 0",
    ),
    "execution named 01": (
        lambda h5: h5["executions"].move("1", "01"),
        "executions must be named 0, 1",
    ),
    "NaN metric": (
        lambda h5: h5["executions/1"].attrs.__setitem__("rms_position_mm", np.nan),
        "attribute 'rms_position_mm': expected a finite number",
    ),
    "text metric": (
        lambda h5: h5["executions/1"].attrs.__setitem__("max_position_mm", "big"),
        "attribute 'max_position_mm': expected a number",
    ),
    "forged metric": (
        lambda h5: h5["executions/1"].attrs.__setitem__("rms_position_mm", 5.12e7),
        "its rms_position_mm is",
    ),
    "components a JSON object": (
        lambda h5: h5.attrs.__setitem__("components", '{"eps_p1": 1}'),
        "attribute 'components': expected a list of names (JSON), found an object",
    ),
    "components not JSON": (
        lambda h5: h5.attrs.__setitem__("components", "[eps_p1"),
        "attribute 'components': not JSON",
    ),
    "rule_names 100000 deep": (
        lambda h5: h5.attrs.__setitem__("rule_names", DEEP),
        "attribute 'rule_names': expected JSON nested at most",
    ),
    "config_files a list": (
        lambda h5: h5.attrs.__setitem__("config_files", "[1, 2]"),
        "attribute 'config_files': expected an object of texts",
    ),
    "joint_names one short": (
        lambda h5: h5["path"].attrs.__setitem__("joint_names", json.dumps(["a", "b"])),
        "attribute 'joint_names': expected 6 names",
    ),
    "soft link loop": (
        lambda h5: h5.__setitem__("loop", h5py.SoftLink("/loop")),
        "'/loop' is a soft link",
    ),
    "soft link in an execution": (
        lambda h5: (
            h5["executions/1"].__delitem__("e_position"),
            h5["executions/1"].__setitem__("e_position", h5py.SoftLink("/executions/1/e_position")),
        ),
        "'/executions/1/e_position' is a soft link",
    ),
    "external link": (
        lambda h5: (
            h5["executions/2"].__delitem__("r"),
            h5["executions/2"].__setitem__("r", h5py.ExternalLink("/etc/passwd", "/")),
        ),
        "'/executions/2/r' is an external link",
    ),
    "dataset declaring 10^12 elements": (
        lambda h5: _replace(
            h5["executions/1"], "e_position", shape=(10**12,), dtype="f8", chunks=(1024,)
        ),
        "dataset 'e_position': expected shape (896,), found (1000000000000,)",
    ),
    "path time declaring 10^12 samples": (
        lambda h5: _replace(h5["path"], "time", shape=(10**12,), dtype="f8", chunks=(1024,)),
        "dataset 'path/time': expected 2 to",
    ),
    "2-D signal declaring 10^6 x 10^6": (
        lambda h5: _replace(
            h5["executions/0"], "tau", shape=(10**6, 10**6), dtype="f8", chunks=(64, 64)
        ),
        "dataset 'tau': expected shape (896, 6)",
    ),
    "text dataset": (
        lambda h5: _replace(h5["executions/1"], "e_orientation", data=np.array([b"x"] * 896)),
        "dataset 'e_orientation': expected numbers",
    ),
    "a group for a dataset": (
        lambda h5: (
            h5["executions/1"].__delitem__("y"),
            h5["executions/1"].create_group("y"),
        ),
        "dataset 'y': expected a dataset, found a group",
    ),
    "unknown dataset": (
        lambda h5: h5["executions/1"].create_dataset("payload", data=np.zeros(3)),
        "dataset 'payload': not part of a run's execution",
    ),
    "unknown root object": (
        lambda h5: h5.create_group("extra"),
        "'/extra': not part of a run",
    ),
    "shape one row short": (
        lambda h5: _replace(h5["executions/2"], "r", data=h5["executions/2/r"][:-1]),
        "dataset 'r': expected shape (896, 6), found (895, 6)",
    ),
    "missing e_orientation": (
        lambda h5: h5["executions/2"].__delitem__("e_orientation"),
        "execution 2",
    ),
    "NaN signal": (
        lambda h5: _replace(
            h5["executions/1"], "q", data=np.where(np.eye(897, 6) > 0, np.nan, 0.0)
        ),
        "dataset 'q': expected finite values, found nan",
    ),
    "status a number": (
        lambda h5: h5.attrs.__setitem__("status", 3),
        "attribute 'status': expected a text",
    ),
    "not an ilccf run": (
        lambda h5: h5.attrs.__setitem__("format", "other-1"),
        "an HDF5 file but not an ilccf run",
    ),
}
#: Edits of the file itself (not through h5py).
FILES: dict[str, tuple[Callable[[Path], None], str]] = {
    "flipped bytes": (_flip, "execution 1: dataset 'e_position': unreadable"),
    "not HDF5": (lambda f: f.write_text("name = 'x'\n"), "not an HDF5 file"),
    "empty file": (lambda f: f.write_bytes(b""), "not an HDF5 file"),
    "truncated": (lambda f: f.write_bytes(f.read_bytes()[:4096]), "run.h5"),
    "a FIFO": (lambda f: (f.unlink(), os.mkfifo(f)), "is not a regular file"),
    "a symbolic link loop": (lambda f: (f.unlink(), os.symlink(f, f)), "run.h5"),
}
CASES = [*HOSTILE, *FILES]


def hostile(run_file: Path, folder: Path, case: str) -> tuple[Path, str]:
    out = copy_of(run_file, folder)
    if case in HOSTILE:
        edit, phrase = HOSTILE[case]
        with h5py.File(out, "a") as h5:
            edit(h5)
    else:
        edit, phrase = FILES[case]
        edit(out)
    return out, phrase


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_report_refuses_a_hostile_run_file(run_file: Path, tmp_path: Path, case: str) -> None:
    bad, phrase = hostile(run_file, tmp_path, case)
    line = refused(["report", str(bad)], tmp_path)
    assert phrase in line and str(bad) in line, line


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
def test_export_refuses_a_hostile_run_file_as_report_does(
    run_file: Path, tmp_path: Path, case: str
) -> None:
    bad, _ = hostile(run_file, tmp_path, case)
    line = refused(["export", str(bad), "-o", str(tmp_path / "out")], tmp_path)
    report = runner.invoke(app, ["report", str(bad)])
    assert " ".join(report.stderr.split()) == line  # one verification, one line
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["mat", "parquet"])
@pytest.mark.parametrize("case", ["index attribute of another execution", "gap in the executions"])
def test_every_format_is_verified(run_file: Path, tmp_path: Path, case: str, fmt: str) -> None:
    bad, phrase = hostile(run_file, tmp_path, case)
    line = refused(["export", str(bad), "-f", fmt, "-o", str(tmp_path / "out")], tmp_path)
    assert phrase in line


@pytest.mark.slow
def test_export_of_a_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "run.h5").mkdir()
    args = ["export", str(tmp_path / "run.h5"), "-o", str(tmp_path / "out")]
    assert "expected a run file, found a directory" in refused(args, tmp_path)


@pytest.mark.slow
def test_a_run_being_written_is_named_by_its_writer(run_file: Path, tmp_path: Path) -> None:
    out = copy_of(run_file, tmp_path)
    lock = RunLock(out).acquire()
    try:
        for args in (["report", str(out)], ["export", str(out), "-o", str(tmp_path / "x")]):
            line = refused(args, tmp_path)
            assert f"the run is being written by pid {os.getpid()}" in line, line
    finally:
        lock.release()
    check_run(out)  # and once the writer is gone, it reads


@pytest.mark.slow
def test_a_lock_left_by_a_dead_writer_is_not_a_writer(run_file: Path, tmp_path: Path) -> None:
    out = copy_of(run_file, tmp_path)
    (tmp_path / ".run.h5.lock").write_text(f"{dead_pid()}\n")  # nobody holds it
    assert check_run(out).attrs["status"] == "complete"


# --- exports into folders -----------------------------------------------------------------------
def exported(run: Path, folder: Path, *options: str, clean: bool = True) -> None:
    result = runner.invoke(app, ["export", str(run), "-o", str(folder), *options])
    assert result.exit_code == 0, result.output
    if clean:  # no temporary folder left beside it
        assert not [p for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")]


@pytest.mark.slow
def test_two_runs_never_mix_in_one_folder(run_file: Path, long_run: Path, tmp_path: Path) -> None:
    folder = tmp_path / "x"
    exported(long_run, folder)
    line = refused(["export", str(run_file), "-o", str(folder)], tmp_path)
    assert "holds the export of another run" in line and "--force" in line
    exported(run_file, folder, "--force")  # replaced whole: none of the long run's files left
    files = sorted(p.name for p in folder.iterdir())
    assert files == ["execution_0.csv", "execution_1.csv", "execution_2.csv", MANIFEST]
    assert json.loads((folder / MANIFEST).read_text())["source"] == str(run_file.resolve())


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["csv", "mat", "parquet"])
def test_exporting_the_same_run_again_replaces_its_export(
    run_file: Path, tmp_path: Path, fmt: str
) -> None:
    folder = tmp_path / "x"
    exported(run_file, folder, "-f", "csv")
    exported(run_file, folder, "-f", fmt)
    names = sorted(p.name for p in folder.iterdir())
    assert MANIFEST in names and json.loads((folder / MANIFEST).read_text())["export_format"] == fmt
    if fmt != "csv":  # replaced whole: no file of the earlier export is left
        assert not any(n.endswith(".csv") for n in names)


@pytest.mark.slow
@pytest.mark.parametrize("force", [False, True])
@pytest.mark.parametrize("content", ["notes.txt", ".hidden", "sub/"])
def test_a_folder_holding_other_files_is_never_written_into(
    run_file: Path, tmp_path: Path, force: bool, content: str
) -> None:
    folder = tmp_path / "x"
    folder.mkdir()
    if content.endswith("/"):
        (folder / content).mkdir()
    else:
        (folder / content).write_text("mine\n")
    args = ["export", str(run_file), "-o", str(folder)] + (["--force"] if force else [])
    line = refused(args, tmp_path)
    assert "not an ilccf export" in line


@pytest.mark.slow
def test_an_earlier_export_without_manifest_needs_force(run_file: Path, tmp_path: Path) -> None:
    folder = tmp_path / "x"
    folder.mkdir()
    for j in range(7):
        (folder / f"execution_{j}.csv").write_text("k [1]\n0\n")
    (folder / ".execution_0.csv.123.part").write_text("half")
    line = refused(["export", str(run_file), "-o", str(folder)], tmp_path)
    assert "an earlier export of an unknown run" in line
    exported(run_file, folder, "--force")
    assert len(list(folder.iterdir())) == 4


@pytest.mark.slow
@pytest.mark.parametrize(
    "where", ["a file", "under a file", "a FIFO", "a dangling link into a file"]
)
def test_an_output_folder_that_cannot_be_one_is_refused(
    run_file: Path, tmp_path: Path, where: str
) -> None:
    target = tmp_path / "x"
    if where == "a file":
        target.write_text("mine")
    elif where == "under a file":
        (tmp_path / "f").write_text("mine")
        target = tmp_path / "f" / "x"
    elif where == "a FIFO":
        os.mkfifo(target)
    else:
        (tmp_path / "f").write_text("mine")
        os.symlink(tmp_path / "f" / "y", target)
    refused(["export", str(run_file), "-o", str(target)], tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["../../x", "/tmp/abs", "a" * 300, "line\nbreak", ".", "..", "", "é/ü"]
)
def test_a_mat_export_stays_inside_its_folder_whatever_the_run_name(
    run_file: Path, tmp_path: Path, name: str
) -> None:
    run = copy_of(run_file, tmp_path)
    with h5py.File(run, "a") as h5:
        h5.attrs["name"] = name
    before = snapshot(tmp_path)
    folder = tmp_path / "out"
    exported(run, folder, "-f", "mat")
    mat = f"{safe_name(name)}.mat"
    assert {p.name for p in folder.iterdir()} == {mat, MANIFEST} and len(mat.encode()) <= 124
    after = snapshot(tmp_path)
    assert {k for k in after if not k.startswith("out")} == set(before)  # nothing outside -o


@pytest.mark.slow
def test_execution_files_sort_in_execution_order(long_run: Path, tmp_path: Path) -> None:
    folder = tmp_path / "x"
    for fmt in ("csv", "parquet"):
        exported(long_run, folder, "-f", fmt, "--force")
        names = sorted(p.name for p in folder.iterdir() if p.name.startswith("execution_"))
        assert names == [f"execution_{j:02d}.{fmt}" for j in range(12)]
        manifest = json.loads((folder / MANIFEST).read_text())
        assert manifest["files"] == names and [e["index"] for e in manifest["executions"]] == list(
            range(12)
        )


@pytest.mark.slow
def test_a_csv_column_is_found_by_its_name(long_run: Path, tmp_path: Path) -> None:
    import pandas as pd

    exported(long_run, tmp_path / "x")
    frame = pd.read_csv(tmp_path / "x" / "execution_10.csv")
    assert list(frame["k"]) == list(range(897)) and "r_joint_1" in frame
    units = json.loads((tmp_path / "x" / MANIFEST).read_text())["columns"]
    assert set(frame.columns) <= set(units) and units["tau_joint_2"] == "N m"


@pytest.mark.slow
def test_stale_export_temporaries_of_dead_processes_are_removed(
    run_file: Path, tmp_path: Path
) -> None:
    from ilccf_cli.storage._files import _host

    pid = dead_pid()
    dead = tmp_path / f".x.{_host()}-{pid}.tmp"
    dead.mkdir()
    (dead / "execution_0.csv").write_text("half")
    aside = tmp_path / f".x.{_host()}-{pid}.old"
    aside.mkdir()
    alive = tmp_path / f".x.{_host()}-{os.getppid()}.tmp"  # a live pid: kept
    alive.mkdir()
    elsewhere = tmp_path / f".x.otherhost-{pid}.tmp"  # another machine's: kept
    elsewhere.mkdir()
    exported(run_file, tmp_path / "x", clean=False)
    assert not dead.exists() and not aside.exists() and alive.exists() and elsewhere.exists()


# --- full disks and a full standard output ------------------------------------------------------
@pytest.fixture
def tiny_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A 512 KB tmpfs (root only; skipped where the mount is refused)."""
    mount = tmp_path / "tiny"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["csv", "mat", "parquet"])
@pytest.mark.parametrize("earlier", [False, True])
def test_export_on_a_full_disk_is_exit_4_and_leaves_the_folder_as_it_was(
    long_run: Path, tiny_disk: Path, fmt: str, earlier: bool
) -> None:
    folder = tiny_disk / "x"
    options = []
    if earlier:  # the folder holds another run's export (one execution, compressed): --force
        small = tiny_disk.parent / "small.h5"
        shutil.copy(long_run, small)
        with h5py.File(small, "a") as h5:
            for j in range(1, 12):
                del h5["executions"][str(j)]
        exported(small, folder, "-f", "mat")
        options = ["--force"]
    args = ["export", str(long_run), "-f", fmt, "-o", str(folder), *options]
    line = refused(args, tiny_disk, code=4)
    assert "No space left on device" in line and "nothing written" in line


def test_sweep_table_on_a_full_disk_keeps_the_last_table(tiny_disk: Path) -> None:
    rows = [{"point": 0, "status": "complete", "x": 1.0}]
    write_table(tiny_disk, rows, ["point"])
    before = snapshot(tiny_disk)
    big = [{"point": i, "status": "complete", "blob": "x" * 4000} for i in range(200)]
    with pytest.raises(StorageError, match="the table as last written is kept"):
        write_table(tiny_disk, big, ["point"])
    assert snapshot(tiny_disk) == before


def test_a_kept_run_on_a_full_disk_leaves_no_part(tiny_disk: Path) -> None:
    with pytest.raises(StorageError, match="cannot keep the point's run file"):
        write_run_file(tiny_disk / "runs", "0_a_12345678.h5", b"x" * (1 << 20))
    assert sorted(p.name for p in (tiny_disk / "runs").iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize(
    "args",
    [
        ["--version"],
        ["--help"],
        ["validate", "{exp}"],
        ["report", "{run}"],
        ["report", "{run}", "--json"],
        ["export", "{run}", "-o", "{tmp}/x"],
        ["schema", "--help"],
        ["fuzzy", "show", str(CONFIGS / "fuzzy/ilccfi_paper.toml")],
    ],
)
def test_a_full_standard_output_is_one_line_and_exit_4(
    run_file: Path, tmp_path: Path, args: list[str]
) -> None:
    exp = run_file.parent / "short.toml"
    filled = [a.format(exp=exp, run=run_file, tmp=tmp_path) for a in args]
    with open("/dev/full", "w") as full:
        proc = cli(*filled, stdout=full)
        _, stderr = proc.communicate(timeout=120)
    line = one_line(stderr, 4, proc.returncode)
    assert "cannot write to standard output (No space left on device)" in line


# --- signals during export ----------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.8, 0.95])
def test_a_signal_during_export_leaves_the_folder_as_it_was_or_complete(
    long_run: Path, tmp_path: Path, signum: int, fraction: float
) -> None:
    folder = tmp_path / "x"
    start = time.monotonic()
    proc = cli("export", str(long_run), "-o", str(folder), stdout=subprocess.DEVNULL)
    proc.communicate(timeout=120)
    whole = time.monotonic() - start
    shutil.rmtree(folder)
    proc = cli("export", str(long_run), "-o", str(folder), stdout=subprocess.DEVNULL)
    time.sleep(fraction * whole)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert left == [], left
    if proc.returncode == 0:  # it had finished
        assert json.loads((folder / MANIFEST).read_text())["executions"]
        return
    one_line(stderr, 128 + signum, proc.returncode)
    assert not folder.exists() or (folder / MANIFEST).is_file()


# --- sweeps: schedulers, folders, the grid, kept runs -------------------------------------------
def tiny_sweep(folder: Path, axes: str = '"regulator.rho" = [0.2, 0.4]', name: str = "t") -> Path:
    exp = short_experiment(folder, iterations=1)
    file = folder / f"{name}.toml"
    file.write_text(f'name = "{name}"\nexperiment = "{exp}"\nkind = "grid"\n\n[axes]\n{axes}\n')
    return file


@pytest.mark.parametrize(
    "address",
    [
        "notaurl",
        "http://127.0.0.1:8786",
        "tcp://host",
        "tcp://127.0.0.1:99999",
        "inproc://x/1/2",
        "",
        "a b:1",
        "tcp://127.0.0.1:0",
        "127.0.0.1:",
    ],
)
def test_a_bad_scheduler_is_refused_before_anything_is_made(tmp_path: Path, address: str) -> None:
    file = tiny_sweep(tmp_path)
    line = refused(
        ["sweep", str(file), "-d", str(tmp_path / "out"), "--scheduler", address], tmp_path
    )
    assert "--scheduler" in line and "expected a Dask scheduler address" in line


@pytest.mark.slow
def test_an_unreachable_scheduler_leaves_no_folder(tmp_path: Path) -> None:
    file = tiny_sweep(tmp_path)
    out = tmp_path / "out"
    line = refused(
        ["sweep", str(file), "-d", str(out), "--scheduler", "tcp://127.0.0.1:9"], tmp_path
    )
    assert "cannot connect" in line and not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize(
    "case", ["a file", ".lock a folder", ".lock a link", "under a file", ".lock a FIFO"]
)
def test_a_bad_sweep_folder_is_refused(tmp_path: Path, case: str) -> None:
    file = tiny_sweep(tmp_path)
    out = tmp_path / "out"
    if case == "a file":
        out.write_text("mine")
    elif case == "under a file":
        (tmp_path / "f").write_text("mine")
        out = tmp_path / "f" / "out"
    else:
        out.mkdir()
        lock = out / ".lock"
        if case == ".lock a folder":
            lock.mkdir()
        elif case == ".lock a FIFO":
            os.mkfifo(lock)
        else:
            os.symlink("/etc/passwd", lock)
    refused(["sweep", str(file), "-d", str(out)], tmp_path)


def fake_table(folder: Path, hashes: list[str], name: str = "other") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rows = [
        {"point": i, "regulator.rho": 0.1 * i, "config_hash": h, "status": "complete"}
        for i, h in enumerate(hashes)
    ]
    write_table(folder, rows, ["point"])
    (folder / "sweep.json").write_text(json.dumps({"name": name, "axes": ["regulator.rho"]}))
    (folder / ".lock").write_text("")


@pytest.mark.slow
@pytest.mark.parametrize("rows", [1, 6])
def test_a_sweep_never_drops_another_sweeps_table(tmp_path: Path, rows: int) -> None:
    from ilccf_cli.sweep import load_sweep, plan

    file = tiny_sweep(tmp_path)
    ours = [t.config_hash for t in plan(load_sweep(file))]
    out = tmp_path / "out"
    fake_table(out, [f"{i:016x}" for i in range(rows)] + ours[:1])
    line = refused(["sweep", str(file), "-d", str(out)], tmp_path)
    assert f"holds {rows} row(s) of the sweep 'other'" in line


@pytest.mark.slow
@pytest.mark.parametrize("n", [400, 100_000])
def test_a_grid_of_too_many_points_is_refused_before_it_is_expanded(tmp_path: Path, n: int) -> None:
    axis = f"{{ start = 0.0, stop = 1.0, num = {n} }}"
    two = f'"regulator.rho" = {axis}\n"learning.n_e" = {axis}'
    file = tiny_sweep(tmp_path, two)
    start = time.perf_counter()
    line = refused(["sweep", str(file), "-d", str(tmp_path / "out")], tmp_path)
    assert "expected at most 100000 points" in line and f"{n} x {n}" in line
    assert time.perf_counter() - start < 30  # not expanded (10^10 points would never end)


META_CASES = {
    "an axis missing from the table": ({"name": "s", "axes": ["regulator.nope"]}, "not a column"),
    "not an object": ([1, 2], "expected a JSON object"),
    "axes not a list": ({"axes": "rho"}, "field 'axes': expected a list"),
    "a bad kind": ({"kind": "spiral", "axes": []}, "field 'kind'"),
    "a name that is a list": ({"name": ["x"], "axes": []}, "field 'name'"),
    "deep JSON": (DEEP, "nested at most"),
    "not JSON": ("{", "not JSON"),
    "not UTF-8": (b"\xff\xfe", "not UTF-8"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", META_CASES)
def test_report_of_a_hostile_sweep_folder_is_one_line(tmp_path: Path, case: str) -> None:
    folder = tmp_path / "s"
    fake_table(folder, ["a" * 16, "b" * 16])
    meta, phrase = META_CASES[case]
    target = folder / "sweep.json"
    if isinstance(meta, bytes):
        target.write_bytes(meta)
    elif isinstance(meta, str):
        target.write_text(meta)
    else:
        target.write_text(json.dumps(meta))
    line = refused(["report", str(folder)], tmp_path)
    assert phrase in line, line


def test_report_of_a_sweep_table_without_point_numbers_is_one_line(tmp_path: Path) -> None:
    folder = tmp_path / "s"
    folder.mkdir()
    write_table(folder, [{"point": 0, "status": "complete"}], ["point"])
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"point": ["x"], "status": ["complete"]}), folder / "results.parquet")
    (folder / "sweep.json").write_text(json.dumps({"name": "s", "axes": []}))
    assert "column 'point'" in refused(["report", str(folder)], tmp_path)


def task(index: int, name: str, digest: str = "0123456789abcdef") -> object:
    from ilccf_cli.sweep import PointTask

    return PointTask(index, {}, (), "e.toml", name, digest)


@pytest.mark.parametrize(
    "names",
    [
        ("a b", "a/b"),
        ("x", "x"),
        ("../../up", "/abs/path"),
        ("a" * 300, "a" * 301),
        ("", "."),
        ("line\nbreak", "line break"),
    ],
)
def test_kept_run_names_are_unique_per_point_and_stay_inside(
    tmp_path: Path, names: tuple[str, str]
) -> None:
    files = [run_file_name(task(i, n), 12) for i, n in enumerate(names)]  # type: ignore[arg-type]
    assert len(set(files)) == 2
    for i, f in enumerate(files):
        assert "/" not in f and len(f.encode()) <= 120 and f.startswith(f"{i:02d}_")
        written = write_run_file(tmp_path / "runs", f, f"run {i}".encode())
        assert written.parent == tmp_path / "runs"
    assert sorted(p.read_text() for p in (tmp_path / "runs").iterdir()) == ["run 0", "run 1"]


def test_a_kept_run_is_never_overwritten(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    first = write_run_file(runs, "0_a_01234567.h5", b"first")
    write_run_file(runs, "0_a_01234567.h5", b"second")
    assert first.read_bytes() == b"first" and [p.name for p in runs.iterdir()] == [first.name]


@pytest.mark.slow
def test_sweep_keeps_one_run_per_point_when_names_sanitise_alike(tmp_path: Path) -> None:
    file = tiny_sweep(tmp_path, 'description = ["a b", "a/b"]')
    out = tmp_path / "out"
    proc = cli("sweep", str(file), "-d", str(out), "--workers", "1", "--keep-runs")
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout + stderr
    assert stderr == "", stderr  # no Dask log line, no resource-tracker warning
    kept = sorted((out / "runs").iterdir())
    assert [p.name[:2] for p in kept] == ["0_", "1_"]
    descriptions = {check_run(p).attrs["description"] for p in kept}
    assert descriptions == {"a b", "a/b"}


# --- stale temporaries of dead processes --------------------------------------------------------
@pytest.mark.slow
def test_a_part_file_of_a_dead_learn_is_removed_by_the_next_learn(
    run_file: Path, tmp_path: Path
) -> None:
    exp = run_file.parent / "short.toml"
    dead = tmp_path / f".r.h5.{dead_pid()}.part"
    dead.write_bytes(b"half a run")
    alive = tmp_path / f".r.h5.{os.getppid()}.part"
    alive.write_bytes(b"being written")
    result = runner.invoke(app, ["learn", str(exp), "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 0, result.output
    assert not dead.exists() and alive.exists()


def test_point_folders_of_dead_workers_are_removed(tmp_path: Path, monkeypatch) -> None:
    from ilccf_cli.cli._sweep import _point_prefix

    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = tmp_path / f"ilccf-point-{dead_pid()}-abc123"
    dead.mkdir()
    (dead / "x.h5").write_bytes(b"partial")
    alive = tmp_path / f"ilccf-point-{os.getppid()}-abc123"
    alive.mkdir()
    assert _point_prefix() == f"ilccf-point-{os.getpid()}-"
    assert not dead.exists() and alive.exists()


@pytest.mark.parametrize(
    ("name", "stale"),
    [
        (".r.h5.{dead}.part", True),
        (".r.h5.{alive}.part", False),
        (".results.parquet.{host}-{dead}.tmp", True),
        (".results.parquet.otherhost-{dead}.tmp", False),
        ("ilccf-point-{dead}-x1y2", True),
        ("r.h5", False),
        (".r.h5.lock", False),
        (".bashrc", False),
    ],
)
def test_what_counts_as_a_stale_temporary(name: str, stale: bool) -> None:
    from ilccf_cli.storage._files import _host

    dead, alive = dead_pid(), os.getppid()
    filled = name.format(dead=dead, alive=alive, host=_host())
    assert (stale_pid(filled) is not None) == stale


# --- the --set argument is named ----------------------------------------------------------------
@pytest.mark.parametrize(
    ("given", "field"),
    [('robot="x.toml"', "robot"), ('path="x.toml"', "path"), ('robot.urdf="x.urdf"', "urdf")],
)
def test_a_missing_file_set_by_set_names_the_argument(
    run_file: Path, tmp_path: Path, given: str, field: str
) -> None:
    exp = run_file.parent / "short.toml"
    line = refused(["learn", str(exp), "-d", str(tmp_path / "o"), "--set", given], tmp_path)
    assert line.startswith(f"error: --set {given}: field '{field}'"), line


@pytest.mark.parametrize("how", ["-o", "--set name"])
def test_a_run_name_over_the_file_system_limit_is_one_line(
    run_file: Path, tmp_path: Path, how: str
) -> None:
    exp = run_file.parent / "short.toml"
    long = "a" * 300
    if how == "-o":
        args = ["learn", str(exp), "-o", str(tmp_path / f"{long}.h5")]
    else:
        args = ["learn", str(exp), "-d", str(tmp_path), "--set", f"name={long}"]
    line = refused(args, tmp_path)
    assert "name too long" in line or "name" in line


# --- signals, full disks and killed workers during a real sweep (slow: a LocalCluster each) -----
def started_sweep(file: Path, out: Path, *options: str) -> subprocess.Popen[str]:
    """`ilccf sweep` on one worker, returned once the cluster is up (its first line printed)."""
    proc = cli(
        "sweep", str(file), "-d", str(out), "--workers", "1", *options, start_new_session=True
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert "point(s) on local cluster" in line, line + proc.stderr.read()  # type: ignore[union-attr]
    return proc


def point_folders() -> set[str]:
    import tempfile

    return {p.name for p in Path(tempfile.gettempdir()).glob("ilccf-point-*")}


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "delay"), [(signal.SIGINT, 1.0), (signal.SIGTERM, 6.0)])
def test_a_signal_during_a_sweep_is_one_line_and_leaves_a_whole_table(
    tmp_path: Path, signum: int, delay: float
) -> None:
    # 9 points of 3 iterations (batched, about 15 s on one worker here), so that the signal at
    # 6 s lands inside the sweep (with 1 iteration a fresh clone's sweep ended before it)
    axes = '"regulator.rho" = [0.2, 0.3, 0.4]\nlearning.n_e = [20, 30, 40]\n'
    axes += "learning.iterations = [3]"
    file = tiny_sweep(tmp_path, axes)
    out = tmp_path / "out"
    before = point_folders()
    proc = started_sweep(file, out)
    time.sleep(delay)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=120)
    if proc.returncode == 0:
        pytest.skip("the sweep ended before the signal")
    one_line(stderr, 128 + signum, proc.returncode)
    time.sleep(2)  # the workers' processes end with the driver
    assert point_folders() <= before  # no point folder of this sweep left
    if out.exists():
        from ilccf_cli.sweep import read_table

        rows = read_table(out)
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".lock"]
        assert all(r["status"] == "complete" for r in rows)
        assert f"{len(rows)} of 9 point(s)" in stderr
    else:
        assert "nothing recorded" in stderr


@pytest.mark.slow
def test_a_sweep_on_a_full_disk_is_exit_4_and_leaves_nothing(tiny_disk: Path) -> None:
    folder = tiny_disk.parent
    file = tiny_sweep(folder, '"regulator.rho" = [0.2]')
    proc = started_sweep(file, tiny_disk / "out", "--keep-runs")  # a run of 1.6 MB: no room
    _, stderr = proc.communicate(timeout=300)
    line = one_line(stderr, 4, proc.returncode)
    assert "No space left on device" in line
    assert list(tiny_disk.iterdir()) == []


@pytest.mark.slow
def test_a_killed_worker_is_a_failed_row_without_a_dask_log_line(tmp_path: Path) -> None:
    psutil = pytest.importorskip("psutil")
    file = tiny_sweep(tmp_path, '"regulator.rho" = [0.2]')
    # --keep-runs: the point writes its run file in its ilccf-point folder while it runs, which
    # tells the busy worker (without it a point writes no file and is over in half a second)
    proc = started_sweep(file, tmp_path / "out", "--keep-runs")
    deadline = time.monotonic() + 60
    killed = False
    while not killed and time.monotonic() < deadline and proc.poll() is None:
        for child in psutil.Process(proc.pid).children(recursive=True):
            try:  # a child may end (or be a zombie) between the listing and the look at it
                busy = any("ilccf-point" in f.path for f in child.open_files()) or (
                    child.cpu_percent(0.05) > 20
                    and "resource_tracker" not in " ".join(child.cmdline())
                )
            except psutil.Error:
                continue
            if busy:
                child.kill()
                killed = True
                break
    stdout, stderr = proc.communicate(timeout=300)
    if not killed:
        pytest.skip("no busy worker found to kill")
    assert "distributed." not in stderr and "Traceback" not in stderr, stderr
    assert "leaked" not in stderr, stderr


@pytest.fixture
def read_only_disk(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A read-only tmpfs holding one empty folder `d` (root only; skipped elsewhere)."""
    mount = tmp_path / "ro"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    (mount / "d").mkdir()
    subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], capture_output=True)


@pytest.mark.slow
@pytest.mark.parametrize("command", ["learn -d", "learn -o", "sweep -d", "export -o"])
def test_a_read_only_file_system_is_one_line(
    run_file: Path, tmp_path: Path, read_only_disk: Path, command: str
) -> None:
    exp = run_file.parent / "short.toml"
    target = read_only_disk / "d"
    args = {
        "learn -d": ["learn", str(exp), "-d", str(target)],
        "learn -o": ["learn", str(exp), "-o", str(target / "r.h5")],
        "sweep -d": ["sweep", str(tiny_sweep(tmp_path)), "-d", str(target)],
        "export -o": ["export", str(run_file), "-o", str(target / "x")],
    }[command]
    refused(args, read_only_disk)


@pytest.mark.slow
@pytest.mark.parametrize("what", ["a folder", "a FIFO", "a link to a file"])
def test_a_run_lock_that_is_not_a_file_is_one_line(
    run_file: Path, tmp_path: Path, what: str
) -> None:
    exp = run_file.parent / "short.toml"
    lock = tmp_path / ".r.h5.lock"
    if what == "a folder":
        lock.mkdir()
    elif what == "a FIFO":
        os.mkfifo(lock)
    else:  # it must not be followed (and the file it names truncated)
        (tmp_path / "precious").write_text("mine")
        os.symlink(tmp_path / "precious", lock)
    line = refused(["learn", str(exp), "-o", str(tmp_path / "r.h5")], tmp_path)
    assert "lock" in line


# --- the path cache: damaged, forged or odd files are misses; writes leave nothing --------------
@pytest.fixture
def cache_module():  # type: ignore[no-untyped-def]
    """scenario/_cache.py (the path cache after the restructure)."""
    return pytest.importorskip("ilccf_cli.scenario._cache")


@pytest.fixture
def cache_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("ILCCF_CACHE_DIR", str(folder))
    monkeypatch.delenv("ILCCF_NO_CACHE", raising=False)
    return folder


@pytest.fixture(scope="module")
def cache_experiment(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from .test_path_cache import experiment_copy

    return experiment_copy(tmp_path_factory.mktemp("cache_exp"))


def _arrays(path: object) -> dict[str, np.ndarray]:
    from .test_path_cache import FIELDS

    return {n: getattr(path, n) for n in FIELDS if getattr(path, n) is not None}


def _npz_with_header(file: Path, key: str, shape: tuple[int, ...]) -> None:
    """An .npz whose q member declares ``shape`` but holds a few bytes."""
    import io
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": shape}
    )
    with zipfile.ZipFile(file, "w") as archive:
        archive.writestr("key.npy", _npy(np.array(key)))
        archive.writestr("q.npy", b"\x93NUMPY\x01\x00" + header.getvalue()[8:] + b"\0" * 64)


def _npy(value: np.ndarray) -> bytes:
    import io

    out = io.BytesIO()
    np.save(out, value)
    return out.getvalue()


CACHE_DAMAGE = [
    "forged q, no digest",
    "forged q, digest of the good arrays",
    "forged q, its own digest under another key",
    "header declaring 10^9 x 6",
    "header declaring 10^12 rows",
    "a FIFO",
    "a folder",
    "a link to /dev/zero",
    "a link to a good file",
    "object array",
    "float32 q",
    "fortran order q",
    "an extra member",
    "zeros",
]


@pytest.mark.slow
@pytest.mark.parametrize("damage", CACHE_DAMAGE)
def test_a_bad_cache_file_is_a_miss_and_changes_no_result(
    cache_module, cache_folder: Path, cache_experiment: Path, monkeypatch, damage: str
) -> None:
    import threading

    from .test_path_cache import assert_same_path, build

    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    reference = build(cache_experiment)
    monkeypatch.delenv("ILCCF_NO_CACHE")
    build(cache_experiment)  # stores the good file
    (file,) = (cache_folder / "paths").glob("*.npz")
    key = file.stem
    good = _arrays(reference)
    forged = dict(good, q=good["q"] + 1e-3)
    file.unlink()
    digest = cache_module.content_digest
    if damage == "forged q, no digest":
        np.savez(file, key=np.array(key), **forged)
    elif damage == "forged q, digest of the good arrays":
        np.savez(file, key=np.array(key), digest=np.array(digest(key, good)), **forged)
    elif damage == "forged q, its own digest under another key":
        np.savez(file, key=np.array(key), digest=np.array(digest("0" * 64, forged)), **forged)
    elif damage == "header declaring 10^9 x 6":
        _npz_with_header(file, key, (10**9, 6))
    elif damage == "header declaring 10^12 rows":
        _npz_with_header(file, key, (10**12,))
    elif damage == "a FIFO":
        os.mkfifo(file)
    elif damage == "a folder":
        file.mkdir()
    elif damage == "a link to /dev/zero":
        os.symlink("/dev/zero", file)
    elif damage == "a link to a good file":
        other = file.with_name("elsewhere.npz")
        np.savez(other, key=np.array(key), digest=np.array(digest(key, good)), **good)
        os.symlink(other, file)
    elif damage == "object array":
        np.savez(file, key=np.array(key), **dict(good, q=good["q"].astype(object)))
    elif damage == "float32 q":
        np.savez(file, key=np.array(key), **dict(good, q=good["q"].astype(np.float32)))
    elif damage == "fortran order q":
        np.savez(file, key=np.array(key), **dict(good, q=np.asfortranarray(good["q"])))
    elif damage == "an extra member":
        np.savez(file, key=np.array(key), extra=np.zeros(3), **good)
    else:
        file.write_bytes(b"\0" * 100_000)
    got: list[object] = []
    worker = threading.Thread(target=lambda: got.append(build(cache_experiment)), daemon=True)
    worker.start()
    worker.join(timeout=120)
    assert got, "the cache read blocked"
    assert_same_path(reference, got[0])  # a miss: computed again, bit for bit
    assert not [p.name for p in (cache_folder / "paths").iterdir() if p.suffix == ".tmp"]


@pytest.mark.parametrize(
    ("value", "on"),
    [
        (None, True),
        ("", True),
        ("0", True),
        ("false", True),
        ("False", True),
        ("no", True),
        ("OFF", True),
        (" 0 ", True),
        ("1", False),
        ("true", False),
        ("yes", False),
        ("on", False),
    ],
)
def test_ilccf_no_cache_understands_false_0_and_no(
    cache_module, cache_folder: Path, monkeypatch, value: str | None, on: bool
) -> None:
    if value is None:
        monkeypatch.delenv("ILCCF_NO_CACHE", raising=False)
    else:
        monkeypatch.setenv("ILCCF_NO_CACHE", value)
    assert (cache_module.cache_dir() == cache_folder) is on


SIGNAL_IN_CACHE_WRITE = """
import os, signal, sys
import numpy as np
real = np.savez
def savez(file, *args, **kwargs):
    real(file, *args, **kwargs)
    os.kill(os.getpid(), {signum})
    import time; time.sleep(5)
np.savez = savez
sys.argv = ["ilccf", "validate", {experiment!r}]
from ilccf_cli._entry import main
main()
"""


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_cache_write_leaves_no_temporary(
    cache_module, cache_folder: Path, cache_experiment: Path, signum: int
) -> None:
    code = SIGNAL_IN_CACHE_WRITE.format(signum=int(signum), experiment=str(cache_experiment))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    one_line(proc.stderr, 128 + signum, proc.returncode)
    assert [p.name for p in (cache_folder / "paths").iterdir()] == []


@pytest.mark.slow
def test_a_temporary_of_a_killed_cache_writer_is_removed_by_the_next_write(
    cache_module, cache_folder: Path, cache_experiment: Path
) -> None:
    from ilccf_cli.storage._files import _host

    from .test_path_cache import build

    paths = cache_folder / "paths"
    paths.mkdir(parents=True)
    dead = paths / f".0123456789abcdef.{_host()}-{dead_pid()}.tmp"
    dead.write_bytes(b"half an npz")
    build(cache_experiment)
    assert [p.suffix for p in paths.iterdir()] == [".npz"]


@pytest.mark.slow
def test_a_full_cache_disk_stores_nothing_and_changes_no_result(
    cache_module, tiny_disk: Path, cache_experiment: Path, monkeypatch
) -> None:
    from .test_path_cache import assert_same_path, build

    monkeypatch.setenv("ILCCF_NO_CACHE", "1")
    reference = build(cache_experiment)
    monkeypatch.delenv("ILCCF_NO_CACHE")
    monkeypatch.setenv("ILCCF_CACHE_DIR", str(tiny_disk / "cache"))
    (tiny_disk / "filler").write_bytes(b"\0" * (500 << 10))  # 12 KB left of 512 KB
    assert_same_path(reference, build(cache_experiment))
    assert [p.name for p in (tiny_disk / "cache" / "paths").iterdir()] == []


@pytest.mark.slow
def test_the_mat_export_holds_samples_by_joints_by_executions(
    long_run: Path, tmp_path: Path
) -> None:
    from scipy.io import loadmat

    exported(long_run, tmp_path / "x", "-f", "mat")
    mat = loadmat(tmp_path / "x" / "case1_fixed_rho025.mat", squeeze_me=True)
    meta = loadmat(tmp_path / "x" / "case1_fixed_rho025.mat", struct_as_record=False)["ilccf"][0, 0]
    with h5py.File(long_run) as h5:
        time_ = h5["path/time"][()]
        assert mat["r"].shape == (897, 6, 12) and mat["e_position"].shape == (897, 12)
        for j in (0, 5, 11):
            g = h5["executions"][str(j)]
            np.testing.assert_array_equal(mat["r"][:-1, :, j], g["r"][()])  # r: k = 0..T-1
            assert np.isnan(mat["r"][-1, :, j]).all()
            np.testing.assert_array_equal(mat["eps"][1:, :, j], g["eps"][()])  # eps: k = 1..T
            np.testing.assert_array_equal(mat["e_position"][1:, j], g["e_position"][()])
    assert float(meta.Ts[0, 0]) == float(time_[1] - time_[0]) == 0.002
    assert float(meta.rho[0, 0]) == 0.25 and str(meta.design[0]) == "robust"
    assert str(meta.status[0]) == "complete" and int(meta.executions[0, 0]) == 12


@pytest.mark.slow
def test_stale_sweep_temporaries_are_removed_by_the_next_sweep(tmp_path: Path) -> None:
    from ilccf_cli.storage._files import _host
    from ilccf_cli.sweep import load_sweep, plan

    file = tiny_sweep(tmp_path)
    out = tmp_path / "out"
    fake_table(out, [t.config_hash for t in plan(load_sweep(file))])  # every point done
    pid = dead_pid()
    stale = [
        out / f".results.parquet.{_host()}-{pid}.tmp",
        out / f".sweep.json.{_host()}-{pid}.tmp",
    ]
    (out / "runs").mkdir()
    stale.append(out / "runs" / f".0_t_01234567.h5.{_host()}-{pid}.tmp")
    for f in stale:
        f.write_bytes(b"half")
    result = runner.invoke(app, ["sweep", str(file), "-d", str(out), "--keep-runs"])
    assert result.exit_code == 0, result.output
    assert "no worker (every point is in the table)" in " ".join(result.output.split())
    assert not any(f.exists() for f in stale)

"""No silent loss of runs: overwrite policy, one writer per file, disk full, damaged files refused.

A short experiment (Case 1 at a 2 ms sample time with the servo at 1 kHz, two iterations, about a
second) is run in-process through the CLI; the concurrent-writer and real-disk-full cases run
subprocesses.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.storage import RunLock, read_run

from .conftest import short_experiment

runner = CliRunner()
ENTRY = "from ilccf_cli._entry import main; main()"


def one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(experiment, a complete run file of it)."""
    folder = tmp_path_factory.mktemp("made")
    exp = short_experiment(folder)
    out = folder / "run.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 0, result.output
    return exp, out


@pytest.mark.slow
def test_an_existing_run_is_replaced_only_with_force(made, tmp_path: Path) -> None:
    exp, run = made
    out = tmp_path / "run.h5"
    shutil.copy(run, out)
    before = out.read_bytes()
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 2
    assert "pass --force to replace it" in one_error_line(result.stderr)
    assert out.read_bytes() == before
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out), "--force"])
    assert result.exit_code == 0, result.output
    assert read_run(out).attrs["status"] == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]  # no .part, no .lock


@pytest.mark.slow
@pytest.mark.parametrize("force", [False, True])
def test_a_file_that_is_not_a_run_is_never_replaced(made, tmp_path: Path, force: bool) -> None:
    exp, _ = made
    for name, content in (("notes.h5", b"my notes\n"), ("other.h5", None)):
        out = tmp_path / name
        if content is None:
            with h5py.File(out, "w") as h5:
                h5["x"] = np.arange(3)
        else:
            out.write_bytes(content)
        before = out.read_bytes()
        args = ["learn", str(exp), "-o", str(out)] + (["--force"] if force else [])
        result = runner.invoke(app, args)
        assert result.exit_code == 2
        assert "is not an ilccf run" in one_error_line(result.stderr)
        assert out.read_bytes() == before


@pytest.mark.slow
def test_output_onto_the_experiments_own_file_is_refused(made) -> None:
    exp, _ = made
    before = exp.read_bytes()
    result = runner.invoke(app, ["learn", str(exp), "-o", str(exp), "--force"])
    assert result.exit_code == 2 and str(exp) in one_error_line(result.stderr)
    assert exp.read_bytes() == before


@pytest.mark.slow
def test_output_naming_a_symlink_loop_is_one_line(made, tmp_path: Path) -> None:
    exp, _ = made
    loop = tmp_path / "loop.h5"
    os.symlink(loop, loop)
    result = runner.invoke(app, ["learn", str(exp), "-o", str(loop)])
    assert result.exit_code == 2 and "symbolic link loop" in one_error_line(result.stderr)


@pytest.mark.slow
def test_a_held_lock_makes_a_second_writer_fail_at_once(made, tmp_path: Path) -> None:
    exp, _ = made
    out = tmp_path / "run.h5"
    lock = RunLock(out).acquire()
    try:
        result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    finally:
        lock.release()
    assert result.exit_code == 2
    line = one_error_line(result.stderr)
    assert f"another ilccf process (pid {os.getpid()}) is writing this run" in line
    assert not out.exists()


@pytest.mark.slow
def test_two_concurrent_learn_processes_one_writes_the_other_fails(made, tmp_path: Path) -> None:
    # 26 executions without learning: long enough for the second to start, and no learning to
    # diverge on the way (the robust design winds up r(0) and saturates after ~10 iterations).
    exp = short_experiment(tmp_path)
    out = tmp_path / "run.h5"
    cmd = [sys.executable, "-c", ENTRY, "simulate", str(exp), "-n", "26", "-o", str(out)]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".run.h5.lock"
    deadline = time.monotonic() + 30
    while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    _, first_err = first.communicate(timeout=60)
    assert first.returncode == 0, first_err
    assert second.returncode == 2
    assert f"another ilccf process (pid {first.pid})" in one_error_line(second.stderr)
    run = read_run(out)
    assert run.attrs["status"] == "complete" and len(run.executions) == 26
    assert not lock.exists()


@pytest.mark.slow
def test_disk_full_keeps_the_completed_executions_with_status_failed(
    made, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    from ilccf_cli.storage._hdf5 import RunWriter

    exp, _ = made
    calls = {"n": 0}
    real = RunWriter._check_space

    def full_at_the_third(self: RunWriter, nbytes: int) -> None:
        calls["n"] += 1
        if calls["n"] == 4:  # the header, executions 0 and 1, then execution 2
            raise OSError(errno.ENOSPC, "No space left on device", "(not written)")
        real(self, nbytes)

    monkeypatch.setattr(RunWriter, "_check_space", full_at_the_third)
    out = tmp_path / "run.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 4
    line = one_error_line(result.stderr)
    assert "cannot write execution 2 (No space left on device)" in line
    assert "kept 2 completed execution(s)" in line and "status 'failed'" in line
    run = read_run(out)
    assert run.attrs["status"] == "failed" and [e.index for e in run.executions] == [0, 1]
    with h5py.File(out) as h5:
        assert "_writing" not in h5["executions"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


@pytest.mark.slow
def test_disk_full_before_the_first_execution_leaves_no_file(
    made, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    from ilccf_cli.storage._hdf5 import RunWriter

    def full(self: RunWriter, nbytes: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device", "(not written)")

    monkeypatch.setattr(RunWriter, "_check_space", full)
    exp, _ = made
    out = tmp_path / "run.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 4 and "no file written" in one_error_line(result.stderr)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_real_full_disk_keeps_the_completed_executions(made, tmp_path: Path) -> None:
    """On a 3 MB tmpfs (needs root; skipped elsewhere): executions that fit are kept."""
    mount = tmp_path / "tiny"
    mount.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(mount)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        exp = short_experiment(tmp_path, iterations=8)
        out = mount / "run.h5"
        result = subprocess.run(
            [sys.executable, "-c", ENTRY, "learn", str(exp), "-o", str(out)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert result.returncode == 4, result.stderr
        assert "No space left on device" in one_error_line(result.stderr)
        run = read_run(out)
        assert run.attrs["status"] == "failed" and len(run.executions) >= 1
        assert [e.index for e in run.executions] == list(range(len(run.executions)))
        assert sorted(p.name for p in mount.iterdir()) == ["run.h5"]
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


# --- report refuses damaged runs ----------------------------------------------------------------
def damaged(made, tmp_path: Path, how: str) -> Path:
    _, run = made
    out = tmp_path / f"{how}.h5"
    shutil.copy(run, out)
    if how == "flipped":
        with h5py.File(out) as h5:
            offset = h5["executions/1/e_position"].id.get_chunk_info(0).byte_offset
        data = bytearray(out.read_bytes())
        for i in range(200):
            data[offset + 64 + i] ^= 0xFF
        out.write_bytes(bytes(data))
        return out
    with h5py.File(out, "a") as h5:
        executions = h5["executions"]
        if how == "no_executions":
            for name in list(executions):
                del executions[name]
        elif how == "no_baseline":
            del executions["0"]
        elif how == "nan":
            data = executions["1/e_position"][()]
            data[5] = np.nan
            del executions["1/e_position"]
            executions["1"].create_dataset("e_position", data=data)
        elif how == "metric":
            executions["1"].attrs["rms_position_mm"] = 5.12e7
        elif how == "shape":
            data = executions["2/r"][()]
            del executions["2/r"]
            executions["2"].create_dataset("r", data=data[:-1])
        elif how == "missing":
            del executions["2/e_orientation"]
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    ("how", "named"),
    [
        ("no_executions", "group 'executions': expected at least execution 0"),
        ("no_baseline", "expected executions 0..2 in a row"),
        ("nan", "execution 1: dataset 'e_position': expected finite values, found nan"),
        ("metric", "execution 1: dataset 'e_position': its rms_position_mm"),
        ("shape", "execution 2: dataset 'r': expected shape (896, 6), found (895, 6)"),
        ("missing", "execution 2"),
        ("flipped", "execution 1: dataset 'e_position': unreadable"),
    ],
)
def test_report_refuses_a_damaged_run_naming_the_dataset(
    made, tmp_path: Path, how: str, named: str
) -> None:
    out = damaged(made, tmp_path, how)
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 2, result.output
    line = one_error_line(result.stderr)
    assert named in line and str(out) in line, line
    assert result.stdout == ""

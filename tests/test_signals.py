"""Real SIGINT and SIGTERM sent to `ilccf learn` subprocesses at seeded random moments.

Each trial starts a short learning run (T = 896, eight iterations, about 1 s in all with start-up
here) and sends one signal, or two in quick succession, at a random moment from start-up to the
end: the moments are fractions of the run's own duration, measured once without a signal, so that
the trials keep landing inside the run however fast it gets.
Claims checked for every trial:

- one signal: exit 128 + signal number (or 0 if the run had already ended), one `error:` line on
  standard error, no traceback, no "Exception ignored"; the file, if any, is a readable run with
  status `interrupted` (or `complete`), executions 0..n-1 with their metrics, no `_writing` group,
  no `.part` or `.lock` file left;
- two signals: exit 130, one line, and a file that is either absent or readable with every
  execution it lists intact.

`ILCCF_SIGNAL_TRIALS=200 pytest tests/test_signals.py` runs more trials (default 6 + 3).
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from ilccf_cli.storage import read_run

from .conftest import short_experiment

TRIALS = int(os.environ.get("ILCCF_SIGNAL_TRIALS", "6"))
ENTRY = "from ilccf_cli._entry import main; main()"


def trial(folder: Path, delays: list[float], signums: list[int]) -> dict[str, object]:
    """Start a run, send ``signums[i]`` after ``delays[i]`` s; return what happened."""
    exp = short_experiment(folder, iterations=8)
    out = folder / "run.h5"
    env = dict(os.environ, COLUMNS="80")
    process = subprocess.Popen(
        [sys.executable, "-c", ENTRY, "learn", str(exp), "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=folder,
    )
    start = time.monotonic()
    sent = 0
    for delay, signum in zip(delays, signums, strict=True):
        time.sleep(max(0.0, start + delay - time.monotonic()))
        if process.poll() is not None:
            break
        process.send_signal(signum)
        sent += 1
    _, stderr = process.communicate(timeout=60)
    return {
        "code": process.returncode,
        "stderr": stderr,
        "sent": sent,
        "out": out,
        "left": sorted(p.name for p in folder.iterdir() if p.suffix in {".part", ".lock"}),
    }


def check_file(out: Path, one_signal: bool) -> str | None:
    """The run's status (None if no file), after checking that it is whole."""
    if not out.exists():
        return None
    run = read_run(out)  # refuses a file that is not a whole run
    assert [e.index for e in run.executions] == list(range(len(run.executions)))
    for e in run.executions:
        assert len(e.signal("e_position")) == 896
    if one_signal:
        with h5py.File(out) as h5:
            assert "_writing" not in h5["executions"]
    return str(run.attrs["status"])


def check_stderr(stderr: str) -> None:
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: interrupted"), stderr


@pytest.fixture(scope="module")
def run_seconds(tmp_path_factory: pytest.TempPathFactory) -> float:
    """Wall time of the trial's run without a signal (start-up included), s."""
    folder = tmp_path_factory.mktemp("unsignalled")
    start = time.monotonic()
    result = trial(folder, [], [])
    elapsed = time.monotonic() - start
    assert result["code"] == 0 and check_file(result["out"], one_signal=True) == "complete", result
    return elapsed


@pytest.mark.slow
@pytest.mark.parametrize("number", range(TRIALS))
def test_one_signal_stops_the_run_at_a_safe_point(
    tmp_path: Path, number: int, run_seconds: float
) -> None:
    rng = random.Random(1000 + number)
    signum = rng.choice([signal.SIGINT, signal.SIGTERM])
    result = trial(tmp_path, [max(0.15, rng.uniform(0.05, 0.95) * run_seconds)], [signum])
    status = check_file(result["out"], one_signal=True)  # type: ignore[arg-type]
    if result["sent"] == 0 or (result["code"] == 0 and status == "complete"):
        # Not counted as a signal sent: the process had ended, or was in os._exit (poll() said
        # alive, the kill reached a process already leaving with its run complete).
        pytest.skip("the run ended before the signal")
    assert result["code"] == 128 + signum, result
    check_stderr(str(result["stderr"]))
    assert status in {None, "interrupted", "complete"}
    assert result["left"] == [], result


@pytest.mark.slow
@pytest.mark.parametrize("number", range(max(1, TRIALS // 2)))
def test_a_second_signal_stops_at_once_and_leaves_a_readable_file(
    tmp_path: Path, number: int, run_seconds: float
) -> None:
    rng = random.Random(2000 + number)
    first = rng.uniform(0.4, 0.9) * run_seconds  # mostly while executions are being written
    result = trial(tmp_path, [first, first + rng.uniform(0.0, 0.02)], [signal.SIGINT] * 2)
    if result["sent"] < 2 or result["code"] == 0:
        pytest.skip("the run ended before the second signal")
    assert result["code"] == 130, result
    check_stderr(str(result["stderr"]))
    check_file(result["out"], one_signal=False)  # type: ignore[arg-type]
    assert not [name for name in result["left"] if name.endswith(".part")], result  # type: ignore[union-attr]


STOP_WHILE_OPENING = """
import os, signal, sys
from pathlib import Path

import numpy as np

from ilccf_cli._signals import INTERRUPTS
from ilccf_cli.storage import RunWriter
from ilccf_cli.storage import _hdf5

file, where = Path(sys.argv[1]), sys.argv[2]
path = {"t": np.arange(4) * 1e-3}
if where == "reopen":  # an existing run (step's loop adds to a copy of it)
    RunWriter(file, {}, path, commit="finish").finish("stepping")


def second_signal(original):
    def patched(self, *args):
        os.kill(os.getpid(), signal.SIGINT)  # the second signal: a stop at once, here
        return original(self, *args)

    return patched


name = "_write_header" if where == "new" else "_check_space"
setattr(_hdf5.RunWriter, name, second_signal(getattr(_hdf5.RunWriter, name)))
INTERRUPTS.install()
with INTERRUPTS.deferred(lambda: "the runs that ended before are complete"):
    os.kill(os.getpid(), signal.SIGINT)  # the first signal waits for a safe point
    if where == "new":
        RunWriter(file, {}, path)
    else:
        RunWriter.reopen(file)
print("not stopped")
"""


@pytest.mark.parametrize("where", ["new", "reopen"])
def test_a_stop_at_once_while_a_run_file_is_being_opened_leaves_no_part_file(
    tmp_path: Path, where: str
) -> None:
    # Deterministic: the second signal lands inside the writer's constructor, before the run
    # has hooked the writer's abandon (learn), or while step's copy of the run is being made.
    file = tmp_path / "run.h5"
    done = subprocess.run(
        [sys.executable, "-c", STOP_WHILE_OPENING, str(file), where],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 130, done.stdout + done.stderr
    assert "stopped at once" in done.stderr and "not stopped" not in done.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if where == "new" else ["run.h5"])
    if where == "reopen":  # the run as it was before the copy: readable, its status kept
        with h5py.File(file, "r") as h5:
            assert h5.attrs["status"] == "stepping" and len(h5["executions"]) == 0

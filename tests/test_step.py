"""``ilccf step``: the real-robot loop through files.

- the first step creates the run and writes r_0 = q_d(0..T−1);
- every bad recording is one line, exit 2, naming the file and what is wrong, and leaves the run
  file byte for byte as it was (the reader-level matrix of tests/test_recording.py, at the CLI);
- the loop played with the simulated robot through ROS 2 bags (and through CSV) for 5
  iterations gives every r_j of ``ilccf learn`` (to 1e-12 rad; in fact bit for bit).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.errors import InputError
from ilccf_cli.storage import (
    RecordingSpec,
    read_bag_command,
    read_recording,
    read_run,
    resample_recording,
)
from tests.test_recording import bad_cases

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "configs/experiments/case1_fixed_rho025_30.toml"
runner = CliRunner()


def _state(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` with the SHA-256 of its bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def first_step(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with run.h5 made by a first `step` of Case 1, and its r0.csv."""
    folder = tmp_path_factory.mktemp("first_step")
    result = runner.invoke(
        app, ["step", str(CASE1), "--run", str(folder / "run.h5"), "-o", str(folder / "r0.csv")]
    )
    assert result.exit_code == 0, result.output + result.stderr
    return folder


def _spec(run: Path) -> RecordingSpec:
    """The recording spec of a run, from what the run file stores."""
    with h5py.File(run) as h5:
        path, limits = h5["path"], h5["limits"]
        q = path["q"][()]
        return RecordingSpec(
            tuple(json.loads(path.attrs["joint_names"])),
            float(path["time"][1] - path["time"][0]),
            len(q) - 1,
            limits["lower"][()],
            limits["upper"][()],
            q,
        )


@pytest.mark.slow
def test_the_first_step_creates_the_run_and_writes_the_desired_path(first_step: Path) -> None:
    run = first_step / "run.h5"
    stored = read_run(run)
    assert stored.executions == []
    assert stored.attrs["mode"] == "step" and stored.attrs["true_error"] == "none"
    spec = _spec(run)
    r0 = read_recording(first_step / "r0.csv")
    assert r0.joints == spec.joints
    assert np.array_equal(r0.positions, spec.desired[:-1])  # q_d(0..T-1), the same doubles
    assert np.array_equal(r0.t, np.arange(spec.samples) * spec.ts)


def test_a_first_step_does_not_replace_a_run_without_force(first_step: Path) -> None:
    run = first_step / "run.h5"
    before = run.read_bytes()
    result = runner.invoke(
        app, ["step", str(CASE1), "--run", str(run), "-o", str(first_step / "x.csv")]
    )
    assert result.exit_code == 2
    assert "an ilccf run already exists here; pass --force" in result.stderr
    assert run.read_bytes() == before and not (first_step / "x.csv").exists()


def _good_readings(run: Path) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Joints, times and a good recording of the run's execution: q_d on a 17-bit grid."""
    spec = _spec(run)
    step = 2 * np.pi / 2**17
    times = np.arange(spec.samples + 1) * spec.ts
    return spec.joints, times, step * np.rint(spec.desired / step)


CASES = sorted(
    bad_cases(("j1", "j2", "j3", "j4", "j5", "j6"), np.arange(201) * 1e-3, np.zeros((201, 6)))
)
#: A few cases run in the fast suite; the whole matrix is marked slow (each call prepares Case 1).
FAST = {"csv missing joint", "bag gap", "csv degrees", "bag wrong message type", "csv ragged row"}


@pytest.mark.parametrize(
    "case", [c if c in FAST else pytest.param(c, marks=pytest.mark.slow) for c in CASES]
)
def test_a_bad_recording_is_one_line_exit_2_and_the_run_file_is_unchanged(
    first_step: Path, tmp_path: Path, case: str
) -> None:
    run = tmp_path / "run.h5"
    shutil.copyfile(first_step / "run.h5", run)
    joints, times, R = _good_readings(run)
    recordings = tmp_path / "recordings"
    recordings.mkdir()
    file = bad_cases(joints, times, R)[case][0](recordings)
    with pytest.raises(InputError) as refused:  # what the reader says of it, for this run
        resample_recording(read_recording(file), _spec(run))
    expected = f"error: {refused.value}"
    before = _state(tmp_path)
    result = runner.invoke(
        app,
        [
            "step",
            str(CASE1),
            "--run",
            str(run),
            "--measured",
            str(file),
            "-o",
            str(tmp_path / "r1.csv"),
        ],
    )
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output + result.stderr
    assert lines == [expected]
    assert str(file) in lines[0] or str(file / "rec.mcap") in lines[0]
    assert "Traceback" not in result.output + result.stderr
    assert _state(tmp_path) == before  # the run byte for byte; no command, no temporary file


@pytest.mark.slow
def test_a_recording_with_columns_in_another_order_is_accepted(
    first_step: Path, tmp_path: Path
) -> None:
    run = tmp_path / "run.h5"
    shutil.copyfile(first_step / "run.h5", run)
    joints, times, R = _good_readings(run)
    order = [5, 2, 0, 4, 1, 3]
    from ilccf_cli.storage import csv_text

    file = tmp_path / "e0.csv"
    file.write_text(csv_text([joints[i] for i in order], times, R[:, order]))
    result = runner.invoke(
        app,
        [
            "step",
            str(CASE1),
            "--run",
            str(run),
            "--measured",
            str(file),
            "-o",
            str(tmp_path / "r1"),
        ],
    )
    assert result.exit_code == 0, result.output + result.stderr
    stored = read_run(run)
    assert [e.index for e in stored.executions] == [0]
    assert np.array_equal(stored.executions[0].signal("encoder"), R)
    names, t, r1 = read_bag_command(tmp_path / "r1")  # a bag folder: a JointTrajectory
    assert names == joints and np.array_equal(r1, stored.executions[0].signal("r_next"))


# --- the loop played with the simulated robot ----------------------------------------------

CASE5 = ROOT / "configs/experiments/case5_fixed_rho030_noisy_30.toml"
ITERATIONS = 5
SETS = ["--set", f"learning.iterations={ITERATIONS}"]


class SimulatedRobot:
    """The simulated robot of an experiment, playing one command at a time as ``learn`` does.

    The same plant and measurement stage as the run loop, kept from one execution to the next
    (the noise generator and the run clock go on; a "continuous" start begins where the last
    execution ended). :meth:`play` returns the encoder readings at k = 0..T: the learning
    measurement before the controller's filter, what a real robot's controller logs.
    """

    def __init__(self, experiment: Path, overrides: list[str]) -> None:
        from ilccf_cli.config import load_experiment, parse_overrides
        from ilccf_cli.experiment import prepare
        from ilccf_cli.plant import make_plant

        prepared = prepare(load_experiment(experiment, parse_overrides(overrides)))
        self.scenario = prepared.scenario
        self.settings = prepared.settings(ITERATIONS + 1, True)
        self.measurement = prepared.measurement()
        self.plant = make_plant(self.scenario, self.settings.substeps, self.settings.engine)
        self.played = 0
        path = self.scenario.path
        self.state = (path.q[0].copy(), np.zeros(self.scenario.true_robot.m))

    def play(self, r: np.ndarray) -> np.ndarray:
        path, m = self.scenario.path, self.scenario.true_robot.m
        if self.settings.start == "rest" or self.played == 0:
            self.state = (path.q[0].copy(), np.zeros(m))
        q0, v0 = self.state
        self.measurement.reset(q0, v0, path.samples)
        response = self.plant.run(r, q0, v0, self.measurement)
        self.state = (response.q[-1].copy(), response.qdot[-1].copy())
        self.played += 1
        return self.measurement.readings(response.q)


@pytest.fixture(scope="module")
def learnt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Case 5 (noise, quantization, 50 Hz filter; the filtered design), learnt for 5 iterations."""
    run = tmp_path_factory.mktemp("learnt") / "learn.h5"
    result = runner.invoke(app, ["learn", str(CASE5), "-o", str(run), *SETS])
    assert result.exit_code == 0, result.output + result.stderr
    return run


def _command(file: Path) -> np.ndarray:
    if file.suffix == ".csv":
        return read_recording(file).positions
    return read_bag_command(file)[2]


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["bag", "csv"])
def test_the_loop_with_the_simulated_robot_gives_every_command_of_learn(
    learnt: Path, tmp_path: Path, fmt: str
) -> None:
    """step writes r_j, the simulated robot plays it, its encoder readings go through the
    recording writer (a ROS 2 bag or CSV), step --measured reads them: r_0..r_5 are learn's."""
    from ilccf_cli.storage import write_bag, write_csv_recording

    robot = SimulatedRobot(CASE5, SETS[1:])
    joints = list(robot.scenario.true_robot.joint_names)
    times = np.arange(robot.scenario.path.samples + 1) * robot.scenario.ts
    ext = ".csv" if fmt == "csv" else ""
    run = tmp_path / "robot.h5"
    base = ["step", str(CASE5), "--run", str(run), *SETS]
    result = runner.invoke(app, [*base, "-o", str(tmp_path / f"r0{ext}")])
    assert result.exit_code == 0, result.output + result.stderr
    commands, played = [], []
    for j in range(ITERATIONS + 1):
        r = _command(tmp_path / f"r{j}{ext}")
        commands.append(r)
        if j == ITERATIONS:
            break
        readings = robot.play(r)
        played.append(readings)
        recording = tmp_path / f"e{j}{ext}"
        if fmt == "csv":
            write_csv_recording(recording, joints, times, readings)
        else:
            write_bag(recording, joints, times, readings)
        out = tmp_path / f"r{j + 1}{ext}"
        result = runner.invoke(app, [*base, "--measured", str(recording), "-o", str(out)])
        assert result.exit_code == 0, result.output + result.stderr
    stepped = read_run(run)
    reference = read_run(learnt)
    assert len(stepped.executions) == ITERATIONS
    for j in range(ITERATIONS + 1):
        r_learn = reference.executions[j].signal("r")
        assert np.max(np.abs(commands[j] - r_learn)) <= 1e-12, j
        assert np.array_equal(commands[j], r_learn), j  # in fact bit for bit
    for j in range(ITERATIONS):
        for name in ("y", "eps", "e_position", "theta", "r_next"):
            assert np.array_equal(
                stepped.executions[j].signal(name), reference.executions[j].signal(name)
            ), (j, name)
        assert (
            stepped.executions[j].attrs["rms_position_mm"]
            == (reference.executions[j].attrs["rms_position_mm"])
        )
    # learn stores the same encoder readings, and export writes them as the bags step reads
    exported = tmp_path / "exported"
    result = runner.invoke(app, ["export", str(learnt), "-f", "rosbag2", "-o", str(exported)])
    assert result.exit_code == 0, result.output + result.stderr
    spec = _spec(learnt)
    for j in range(ITERATIONS):
        assert np.array_equal(reference.executions[j].signal("encoder"), played[j]), j
        bag = resample_recording(read_recording(exported / f"execution_{j}"), spec)
        assert np.array_equal(bag, played[j]), j
    # learning happened: the measured RMS error fell from the baseline
    rms = [e.attrs["rms_position_mm"] for e in stepped.executions]
    assert rms[-1] < 0.5 * rms[0], rms

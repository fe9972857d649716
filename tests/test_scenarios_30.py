"""The 30-iteration standard scenarios under the filtered design (issue 11), as run in CI.

Each test states a target of issue 11. The targets this design does not meet are marked
``xfail(strict=True)`` with the reason (README, "The filtered design: measured"): they fail today
and the mark turns into an error the day they pass, so the mark cannot outlive the gap.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.learning import local_divergence_history
from ilccf_cli.report import load_run, summarize
from ilccf_cli.robot import load_model

from .conftest import CONFIGS

FIXED = (
    "case1_fixed_rho025_30",
    "case5_fixed_rho030_noisy_30",
    "case5_fixed_rho030_noisy_model10_30",
)
FUZZY = ("case3_ilccfu_30", "case4_ilccfi_30", "case6_ilccfi_noisy_30")
ALL = FIXED + FUZZY
MODEL = load_model(CONFIGS / "robots" / "ra610.urdf")
EFFORT = np.asarray(MODEL.effortLimit, dtype=float)  # 2000 2000 1000 500 500 200 N m
LOWER = np.asarray(MODEL.lowerPositionLimit, dtype=float)
UPPER = np.asarray(MODEL.upperPositionLimit, dtype=float)


class Run:
    """The stored executions of one run file, read once."""

    def __init__(self, file: Path) -> None:
        with h5py.File(file, "r") as h5:
            self.attrs = dict(h5.attrs)
            groups = [h5["executions"][str(j)] for j in sorted(map(int, h5["executions"]))]
            self.rms = np.array([g.attrs["rms_position_mm"] for g in groups])
            self.rms_true = np.array([g.attrs["rms_position_mm_true"] for g in groups])
            self.tau_demand = np.array([g["tau_demand"][()] for g in groups])
            self.qdot = np.array([g["qdot"][()] for g in groups])
            self.r = np.array([g["r"][()] for g in groups])
            self.r_last_next = groups[-1]["r_next"][()]
            self.theta = [g["theta"][()] for g in groups[1:]]
            self.e_true_last = groups[-1]["e_position_true"][()]
            self.execution_attrs = [dict(g.attrs) for g in groups]
            self.limits = {k: h5["limits"][k][()] for k in ("effort", "velocity", "lower", "upper")}
        self.floor = float(self.attrs["measurement_floor_mm"])


STORED_COUNTS = ("saturated_samples", "velocity_samples", "command_outside_samples")


def limit_violations(run: Run) -> dict[str, int]:
    """Samples beyond the robot's limits, recounted from the signals, and stored verdicts.

    ``tau_demand``: samples (any joint, any execution) whose demanded torque exceeds the effort
    limit (the applied ``tau`` is clipped and cannot show it); ``velocity``: true joint speeds
    above the velocity limit; ``command``: commands r of every execution and the last r_next
    outside the joint limits; ``stored``: executions whose stored ``admissible`` is false or
    whose stored saturation, velocity or command counts are not zero.
    """
    lim = run.limits
    commands = np.concatenate([run.r, run.r_last_next[None]])
    stored = sum(
        1
        for a in run.execution_attrs
        if not bool(a["admissible"]) or any(int(a[c]) != 0 for c in STORED_COUNTS)
    )
    return {
        "tau_demand": int(np.sum(np.any(np.abs(run.tau_demand) > lim["effort"], axis=-1))),
        "velocity": int(np.sum(np.any(np.abs(run.qdot) > lim["velocity"], axis=-1))),
        "command": int(
            np.sum(np.any((commands < lim["lower"]) | (commands > lim["upper"]), axis=-1))
        ),
        "stored": stored,
    }


def assert_within_limits(run: Run) -> None:
    """Fail with the counts when any sample of ``run`` leaves the robot's limits."""
    found = limit_violations(run)
    assert not any(found.values()), f"beyond the limits: {found}"


@pytest.fixture(scope="module")
def runs(standard_runs: dict[str, Path]) -> dict[str, Run]:
    return {name: Run(standard_runs[name]) for name in ALL}


def test_every_30_iteration_run_is_complete_with_30_learning_iterations(runs) -> None:
    for name, run in runs.items():
        assert run.attrs["status"] == "complete", name
        assert run.attrs["design"] == "filtered", name
        assert len(run.rms) == 31, name


@pytest.mark.parametrize("name", FIXED)
def test_fixed_rho_best_measured_rms_is_at_most_twice_the_floor(runs, name: str) -> None:
    run = runs[name]
    assert run.rms[1:].min() <= 2.0 * run.floor


@pytest.mark.parametrize("name", ALL)
def test_rms_at_iteration_30_measured_and_true_is_at_most_1_3_times_the_best(runs, name) -> None:
    run = runs[name]
    assert run.rms[30] <= 1.3 * run.rms[1:].min()
    assert run.rms_true[30] <= 1.3 * run.rms_true[1:].min()


@pytest.mark.parametrize("name", ALL)
def test_local_divergence_at_iteration_30_is_at_most_2_percent_of_T_by_m1_and_m2(
    standard_runs: dict[str, Path], name: str
) -> None:
    # Issue 11's target, by the definitions of SPEC section 8 (issue 21), recomputed from the
    # signals by the report. The old count (measured error against the RMS floor) flagged
    # 17-32 % here: noise at the floor (test_a_frozen_command_replayed_...).
    summary = summarize(load_run(standard_runs[name]))
    last = summary.executions[-1]
    assert last.index == 30
    T = last.samples
    assert last.local_divergence_m1 is not None and last.local_divergence_m1 <= 0.02 * T
    assert last.local_divergence_m2 is not None and last.local_divergence_m2 <= 0.02 * T


@pytest.mark.slow
def test_the_robust_design_case1_is_flagged_by_m1_and_m2_by_iteration_8(tmp_path: Path) -> None:
    # The robust design over-learns near the floor (F5): measured on 851a5cc, M1 first flags
    # more than 2 % of T at iteration 5 (64 samples; 134 at 6, 693 at 10), M2 at 7 (47).
    out = tmp_path / "robust.h5"
    result = CliRunner().invoke(
        app,
        [
            "learn",
            str(CONFIGS / "experiments/case1_fixed_rho025.toml"),
            "--set",
            "learning.iterations=8",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    run = load_run(out)
    summary = summarize(run)
    assert len(summary.executions) == 9
    m1, m2 = summary.divergence_first("m1"), summary.divergence_first("m2")
    assert m1 is not None and m1 <= 8
    assert m2 is not None and m2 <= 8
    # ... while its measured RMS error still looks converged to a reader of the RMS alone
    assert summary.executions[8].rms_position_mm < 3.0 * run.floor_mm


@pytest.mark.parametrize("name", ALL)
def test_demanded_torque_speed_and_commands_stay_within_the_limits_and_runs_admissible(
    runs, name: str
) -> None:
    # The demanded torque (the applied tau is clipped to the effort limit by construction), the
    # true joint speed, every command, and the stored verdicts of every execution.
    assert np.array_equal(runs[name].limits["effort"], EFFORT)  # the URDF's limits are stored
    assert_within_limits(runs[name])


@pytest.mark.parametrize(
    "alter, kind",
    [
        ("tau_demand", "tau_demand"),
        ("qdot", "velocity"),
        ("r", "command"),
        ("admissible", "stored"),
        ("saturated_samples", "stored"),
        ("velocity_samples", "stored"),
        ("command_outside_samples", "stored"),
    ],
)
def test_the_limit_checks_catch_one_violation_in_an_altered_copy_of_a_run_file(
    standard_runs: dict[str, Path], tmp_path: Path, alter: str, kind: str
) -> None:
    # One sample of one execution of a copy of Case 1 pushed just beyond a limit (or one stored
    # verdict flipped): the check that passes on the real runs must fail on it, naming the kind.
    copy = tmp_path / "altered.h5"
    shutil.copyfile(standard_runs["case1_fixed_rho025_30"], copy)
    with h5py.File(copy, "r+") as h5:
        g = h5["executions"]["17"]
        limits = {k: h5["limits"][k][()] for k in ("effort", "velocity", "lower", "upper")}
        if alter == "tau_demand":
            g["tau_demand"][900, 2] = -1.0001 * limits["effort"][2]
        elif alter == "qdot":
            g["qdot"][400, 4] = 1.0001 * limits["velocity"][4]
        elif alter == "r":
            g["r"][1000, 1] = limits["upper"][1] + 1e-6
        elif alter == "admissible":
            g.attrs["admissible"] = False
        else:
            g.attrs[alter] = 1
    assert limit_violations(Run(copy))[kind] == 1
    with pytest.raises(AssertionError, match=kind):
        assert_within_limits(Run(copy))


@pytest.mark.parametrize("name", ALL)
def test_every_command_lies_within_the_joint_limits(runs, name: str) -> None:
    r = np.concatenate([runs[name].r, runs[name].r_last_next[None]])
    assert np.all((r >= LOWER) & (r <= UPPER))


MODEL_ERROR = {  # the uniform model error delta of the runs that have one
    "case5_fixed_rho030_noisy_30": 0.05,
    "case6_ilccfi_noisy_30": 0.05,
    "case5_fixed_rho030_noisy_model10_30": 0.10,
}


@pytest.mark.parametrize("name", ALL)
def test_r0_drifts_less_than_1e_3_rad_over_the_30_iterations(runs, name: str) -> None:
    # Drift = change of r(0) over the iterations (F6: 0.055 rad per iteration, 1.44 rad at 30).
    # With the exact model r(0) does not move at all. With a model error the first updates move
    # r(0) once, to meet the sag that the wrong gravity model causes from k = 1 (closed form
    # delta M^-1 g / Kp: 3.8e-3 and 5.2e-3 rad on joints 2 and 3 at 5 %, twice that at 10 %),
    # and it stays there: no change from iteration 10 on.
    run = runs[name]
    r0 = np.concatenate([run.r[:, 0], run.r_last_next[None, 0]])
    assert np.abs(r0[10:] - r0[10]).max() < 1e-3
    if name not in MODEL_ERROR:
        assert np.abs(r0 - r0[0]).max() < 1e-3
    else:
        assert np.abs(r0 - r0[0]).max() < 0.2 * MODEL_ERROR[name]


# Issue 21: the true error anywhere in the execution, the ends included (the measurement's filter
# hides the last samples; a model error sags the robot at the first ones).
FLOOR_LEVEL = tuple(n for n in ALL if n != "case3_ilccfu_30")


@pytest.mark.parametrize("name", FLOOR_LEVEL)
def test_true_max_position_error_anywhere_at_iteration_30_is_at_most_6_times_the_floor(
    runs, name: str
) -> None:
    run = runs[name]
    assert run.e_true_last.max() <= 6.0 * run.floor


def test_ilccfu_true_max_at_iteration_30_is_at_most_3_times_its_own_true_rms(runs) -> None:
    # Case 3 is still falling at 6.7x the floor: its own RMS is the scale
    run = runs["case3_ilccfu_30"]
    assert run.e_true_last.max() <= 3.0 * run.rms_true[30]


def test_a_10_percent_model_error_leaves_no_command_doublet_at_the_start(runs) -> None:
    # Before the boundary zones r(0), r(1) formed a +22.9/-44.6 mrad doublet on joints 2 and 3:
    # the largest learnt neighbour-to-neighbour change of r was at the start, 3x the rest.
    run = runs["case5_fixed_rho030_noisy_model10_30"]
    learnt = np.concatenate([run.r, run.r_last_next[None]]) - run.r[0]
    steps = np.abs(np.diff(learnt, axis=1)).max(axis=2)  # (executions + 1, T - 1)
    assert steps[:, :5].max() < steps[:, 5:].max()


def test_ilccfi_rho_starts_small_and_rises_toward_its_upper_bound(runs) -> None:
    # Figure 8 with universes relative to the floor: fast while the error is large, slow near it
    rho = [theta[:, 0].mean() for theta in runs["case4_ilccfi_30"].theta]
    assert rho[0] < 0.3 and rho[-1] > 0.75


def test_theta_of_the_sugeno_run_steps_but_its_commands_stay_admissible(runs) -> None:
    # F7: ILCCfu's Theta jumps (fallbacks, rule changes); smoothed along k it no longer becomes a
    # doublet of 25 rad and 75,590 N m in the command (robust design, issue 11)
    run = runs["case3_ilccfu_30"]
    assert max(np.abs(np.diff(theta[:, 0])).max() for theta in run.theta) > 0.2
    jumps = np.abs(np.diff(run.r - run.r[0], axis=1))  # learnt part, neighbour to neighbour
    assert jumps.max() < 0.1  # measured 0.061 rad; the robust design: 25.5 rad (F7)


@pytest.fixture(scope="module")
def ideal_case1(tmp_path_factory: pytest.TempPathFactory) -> np.ndarray:
    """RMS per execution of Case 1 under the filtered design with an ideal measurement, 3 it."""
    folder = tmp_path_factory.mktemp("ideal30")
    text = (CONFIGS / "experiments/case1_fixed_rho025_30.toml").read_text()
    text = text.split("\n[measurement]")[0].replace('"../', f'"{CONFIGS}/')
    text = text.replace("iterations = 30", "iterations = 3").replace("_30", "_ideal")
    (folder / "ideal.toml").write_text(text)
    result = CliRunner().invoke(
        app, ["learn", str(folder / "ideal.toml"), "-o", str(folder / "i.h5")]
    )
    assert result.exit_code == 0, result.output
    return Run(folder / "i.h5").rms


@pytest.mark.parametrize(
    "j",
    [
        pytest.param(
            1,
            marks=pytest.mark.xfail(
                strict=True,
                reason="0.3235: the quadratic sphere component eps_p1 at 8.6 mm errors (README)",
            ),
        ),
        2,
        3,
    ],
)
def test_ideal_case1_rms_ratio_of_iterations_1_to_3_is_within_0_25_plus_minus_0_07(
    ideal_case1, j: int
) -> None:
    ratio = ideal_case1[j] / ideal_case1[j - 1]
    assert abs(ratio - 0.25) <= 0.07


REPLAYS = 20


def _replays(standard_runs: dict[str, Path], name: str) -> tuple[list, list, float]:
    """Iteration 30's command of run ``name`` executed REPLAYS times, learning off.

    Every replay starts at rest on the path start and draws the noise afresh (the noise clock
    runs on, as in a run; with the generator advanced by 30 executions a replay is the run's
    execution 30, bit for bit). In Cases 5 and 6 the noise reaches the servo's feedback too, so
    the true error differs between replays (benchmarks/frozen_replay_m2.py). Returns the
    measured and true position contour errors of each replay and the run's local-divergence
    floor (mm).
    """
    from ilccf_cli.config import load_experiment
    from ilccf_cli.experiment import measured_errors as _measured_errors
    from ilccf_cli.experiment import prepare, reported
    from ilccf_cli.plant import PinocchioPlant as Plant

    prepared = prepare(load_experiment(CONFIGS / f"experiments/{name}.toml"))
    scenario, measurement = prepared.scenario, prepared.measurement()
    with h5py.File(standard_runs[name], "r") as h5:
        r = h5["executions"]["30"]["r"][()]
        floor = float(h5.attrs["local_divergence_floor_mm"])
    plant = Plant(
        scenario.true_robot,
        scenario.nominal_robot,
        scenario.kp,
        scenario.kd,
        scenario.ts,
        scenario.servo_ticks,
        1,
    )
    T = scenario.path.samples
    measured, true = [], []
    for _ in range(REPLAYS):
        q0, v0 = scenario.path.q[0].copy(), np.zeros(scenario.true_robot.m)
        measurement.reset(q0, v0, T)
        response = plant.run(r, q0, v0, measurement, None)
        measured.append(_measured_errors(scenario, response.y, True)[2])
        true.append(reported(scenario, response.q[1:])[0])
    return measured, true, floor


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "case5_fixed_rho030_noisy_30",
        pytest.param(
            "case6_ilccfi_noisy_30",
            marks=pytest.mark.xfail(
                strict=True,
                reason="not met: M2 flags 78 samples (4.4 % of T) at replay 19. The servo's noisy "
                "feedback makes the true error differ between replays (up to 2.6x the floor at "
                "k = 1315); over 100 replays 4 % of them exceed 2 % (6 % with the command of "
                "851a5cc, whose first 20 were clean by chance). docs/results.md",
            ),
        ),
    ],
)
def test_a_frozen_command_replayed_20_times_is_flagged_by_m2_on_at_most_2_percent_of_T(
    standard_runs: dict[str, Path], name: str
) -> None:
    # No learning: whatever a definition flags here is noise. The target is that M2 stays within
    # 2 % of T on every replay; the old count (measured error above twice its best so far and
    # above the floor) flags more than 2 % within a few replays (23 % after 20, issue 21). This
    # seed's 20 replays are a sample: over 100, M2 exceeds 2 % in 1 % (Case 5) and 4 % (Case 6)
    # of the replays, as the noise through the servo moves the true error itself (docs/results.md,
    # "M2 on a frozen command").
    measured, true, floor = _replays(standard_runs, name)
    T = measured[0].size
    flags = local_divergence_history(measured, true, floor)
    assert max(f.m2_count for f in flags) <= 0.02 * T
    best, old = None, []
    for e in measured:
        old.append(0 if best is None else int(np.sum((e > 2.0 * best) & (e > floor))))
        best = e if best is None else np.minimum(best, e)
    assert max(old) > 0.02 * T

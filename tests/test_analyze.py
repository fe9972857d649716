"""`ilccf analyze`: the per-joint factor, the lifted matrix, the noise gain against simulation."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    JointLearning,
    Rational,
    ZeroPhase,
    bands_above,
    inverse_series,
    learning_filter,
    lifted_figures,
    loop_filter,
    markov_sequence,
    sampled_data_loop,
    surrogate_loop,
    zoh_loop,
)
from ilccf_cli.plant._measurement import butterworth

from .conftest import CONFIGS
from .loops import KD, KP, TS

runner = CliRunner()
W = np.linspace(0.0, np.pi, 4001)
F_HZ = W / (2.0 * np.pi * TS)
FILTER_50HZ = Rational(*butterworth(50.0, 2, 1.0 / TS))


def joint(plant, design, j: int = 0, n_e: int | None = None, **filters) -> JointLearning:
    return JointLearning("j", (loop_filter(plant, j),), learning_filter(design, j, n_e), **filters)


# --- the pure core --------------------------------------------------------------------------


def test_rational_impulse_matches_the_markov_parameters_of_the_loop() -> None:
    loop = zoh_loop(KP, KD, TS)
    h = markov_sequence(loop, 2, 40)
    expected = [loop.markov(s)[2, 2] for s in range(40)]
    np.testing.assert_allclose(h, expected, rtol=1e-10, atol=1e-18)


def test_inverse_series_reproduces_f1_the_gain_29_samples_later_is_3_96_times_the_first() -> None:
    g = inverse_series(markov_sequence(zoh_loop(KP, KD, TS), 0, 30), 30)
    assert g[29] / g[0] == pytest.approx(-3.9607, abs=1e-4)
    h = markov_sequence(zoh_loop(KP, KD, TS), 0, 30)
    np.testing.assert_allclose(np.convolve(h, g)[:30], np.eye(30)[0], atol=1e-9)


def test_untruncated_design_on_its_own_model_learns_every_frequency_by_rho() -> None:
    for loop in (zoh_loop(KP, KD, TS), sampled_data_loop(KP, KD, TS)):
        model = JointLearning("j", (loop_filter(loop, 1),), learning_filter(loop, 1, None))
        np.testing.assert_allclose(model.factor(0.25, W[:-1]), 0.25, rtol=1e-6)
        np.testing.assert_allclose(model.lifted(0.25, 60)[0], 0.25 * np.eye(60), atol=1e-9)


@pytest.mark.slow
def test_r1_surrogate_learns_by_the_closed_form_of_spec() -> None:
    # SPEC R1: each frequency is learnt by 1 - (1 - rho) cos(w/2) e^{-iw/2}
    plant = sampled_data_loop(KP, KD, TS)
    for j in range(6):
        model = joint(plant, surrogate_loop(plant), j, n_e=30)
        expected = np.abs(1.0 - 0.75 * np.cos(W / 2) * np.exp(-0.5j * W))
        np.testing.assert_allclose(model.factor(0.25, W), expected, atol=1e-9)
        figures = lifted_figures(model.lifted(0.25, 200)[0])
        assert figures.norm_2 < 1.0  # monotonic in the 2-norm, the paper's bound (69)


@pytest.mark.slow
def test_lifted_matrix_on_a_long_window_acts_as_the_factor_at_interior_frequencies() -> None:
    plant = sampled_data_loop(KP, KD, TS)
    model = joint(plant, surrogate_loop(plant), 2, n_e=30, measurement=FILTER_50HZ)
    n = 3000
    E = model.lifted(0.25, n)[0]
    k = np.arange(n)
    middle = slice(1000, 2000)
    for f in (5.0, 20.0, 62.5, 150.0):
        w = 2.0 * np.pi * f * TS
        x = np.exp(1j * w * k)
        y = E @ x
        gain = y[middle] / x[middle]
        expected = model.transfer(0.25, np.array([w]))[0, 0]
        np.testing.assert_allclose(gain, expected, rtol=1e-6)


def test_paper_design_truncated_at_30_diverges_untruncated_does_not() -> None:
    # F1 on the joint-1 loop alone with the exact model as plant, rho = 0.25
    zoh = zoh_loop(KP, KD, TS)
    truncated = lifted_figures(joint(zoh, zoh, 0, n_e=30).lifted(0.25, 200)[0])
    untruncated = lifted_figures(joint(zoh, zoh, 0, n_e=None).lifted(0.25, 200)[0])
    assert truncated.norm_2 > 1e4
    assert truncated.spectral_radius == pytest.approx(0.25)  # triangular: its diagonal
    assert untruncated.norm_2 == pytest.approx(0.25, abs=1e-8)
    e0 = np.full(200, 7.2e-4)
    E = joint(zoh, zoh, 0, n_e=30).lifted(0.25, 200)[0]
    assert np.sqrt(np.mean((E @ E @ e0) ** 2)) > 1e5 * 7.2e-4  # SPEC: 7.2e-4 -> 14 -> 6e5
    # on the servo at the learning rate (zero at -1) the untruncated ZOH inverse stays below 1
    sampled = sampled_data_loop(KP, KD, TS)
    assert joint(sampled, zoh, 0).factor(0.25, W).max() <= 1.0 + 1e-9


def test_the_50hz_filter_makes_the_factor_exceed_1_above_about_36hz_f4() -> None:
    plant = sampled_data_loop(KP, KD, TS)
    model = joint(plant, surrogate_loop(plant), 0, n_e=30, measurement=FILTER_50HZ)
    bands = bands_above(F_HZ, model.factor(0.25, W))
    assert len(bands) == 1
    assert 30.0 < bands[0][0] < 45.0 and bands[0][1] > 450.0
    # the F-only figure of the README's F4: 1.13 at 50 Hz for rho = 0.25
    w50 = np.array([2 * np.pi * 50 * TS])
    assert abs(1 - 0.75 * FILTER_50HZ.response(w50)[0]) == pytest.approx(1.13, abs=0.005)


def test_zero_phase_filter_has_no_phase_and_a_symmetric_lifted_matrix() -> None:
    Q = ZeroPhase(FILTER_50HZ)
    r = Q.response(W)
    np.testing.assert_allclose(r.imag, 0.0, atol=1e-15)
    np.testing.assert_allclose(r.real, np.abs(FILTER_50HZ.response(W)) ** 2)
    M = Q.lifted(50)
    np.testing.assert_allclose(M, M.T)
    assert not np.allclose(np.triu(M, 1), 0.0)
    figures = lifted_figures(M)
    assert figures.spectral_radius == pytest.approx(np.abs(np.linalg.eigvalsh(M)).max())


def test_advance_puts_the_impulse_response_above_the_diagonal() -> None:
    lead = Rational([1.0, 0.5], advance=2)
    M = lead.lifted(6)
    assert M[0, 2] == 1.0 and M[1, 2] == 0.5 and M[2, 2] == 0.0
    np.testing.assert_allclose(lead.response(W), np.exp(2j * W) * (1 + 0.5 * np.exp(-1j * W)))


def test_bands_above_one_are_the_intervals_over_the_level() -> None:
    f = np.arange(10.0)
    factor = np.array([0.5, 1.2, 1.3, 0.9, 1.0, 1.1, 0.2, 0.3, 2.0, 2.0])
    assert bands_above(f, factor) == [(1.0, 2.0), (5.0, 5.0), (8.0, 9.0)]


def test_bad_operators_are_refused_with_the_value() -> None:
    with pytest.raises(InputError, match=r"a\[0\] must be nonzero"):
        Rational([1.0], [0.0, 1.0])
    with pytest.raises(InputError, match="advance must be an integer >= 0, found -1"):
        Rational([1.0], advance=-1)
    with pytest.raises(InputError, match="window n must be an integer >= 1"):
        Rational([1.0]).lifted(0)
    with pytest.raises(InputError, match="at least one true loop"):
        JointLearning("j", (), Rational([1.0]))


# --- experiments: prediction against simulation ------------------------------------------------


UNTRUNCATED_PAPER = 'design = "untruncated"\nmodel = "zoh"\nsurrogate = false\ntangential = false'


def _experiment(folder: Path, name: str, base: str, replace: dict[str, str]) -> Path:
    text = (CONFIGS / "experiments" / base).read_text().replace('"../', f'"{CONFIGS}/')
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    out = folder / f"{name}.toml"
    out.write_text(text)
    return out


@pytest.fixture(scope="module")
def experiments(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("analyze")
    case1 = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    ideal = folder / "case1_ideal.toml"
    ideal.write_text(case1.split("\n[measurement]")[0].replace('"../', f'"{CONFIGS}/'))
    untruncated = _experiment(
        folder,
        "paper_untruncated",
        "case1_paper_design.toml",
        {'design = "paper"\nn_e = 30': UNTRUNCATED_PAPER},
    )
    return {
        "case1": CONFIGS / "experiments/case1_fixed_rho025.toml",
        "case1_ideal": ideal,
        "paper": CONFIGS / "experiments/case1_paper_design.toml",
        "paper_untruncated": untruncated,
        "case5": CONFIGS / "experiments/case5_fixed_rho030_noisy.toml",
        "case6": CONFIGS / "experiments/case6_ilccfi_noisy.toml",
    }


_DOCUMENTS: dict[str, dict] = {}


def analysed(experiments: dict[str, Path], name: str) -> dict:
    if name not in _DOCUMENTS:
        result = runner.invoke(app, ["analyze", str(experiments[name]), "--json"])
        assert result.exit_code == 0, result.output
        _DOCUMENTS[name] = json.loads(result.stdout)
    return _DOCUMENTS[name]


def _rms_per_execution(file: Path) -> list[float]:
    with h5py.File(file, "r") as h5:
        groups = [h5["executions"][str(j)] for j in sorted(map(int, h5["executions"]))]
        return [float(g.attrs["rms_position_mm"]) for g in groups]


def test_case1_ideal_prediction_matches_the_measured_ratios_of_iterations_1_to_3(
    experiments, standard_runs
) -> None:
    doc = analysed(experiments, "case1_ideal")
    rms = _rms_per_execution(standard_runs["case1_ideal"])
    measured = [rms[j + 1] / rms[j] for j in range(3)]  # 0.32, 0.29, 0.26
    predicted = doc["predicted_ratios"][:3]
    np.testing.assert_allclose(predicted, measured, rtol=0.15)
    # the linear low-band factor is rho: what the ratios tend to once the error is small
    for j in doc["joints"]:
        assert j["rho_mean"]["factor_dc"] == pytest.approx(0.25, abs=1e-9)
        assert j["rho_mean"]["factor_error_band"] == pytest.approx(0.25, abs=0.01)
    assert rms[6] / rms[5] == pytest.approx(0.25, rel=0.02)
    assert doc["verdict"] == "converges monotonically"


@pytest.mark.slow
def test_paper_design_is_predicted_to_diverge_and_untruncated_it_is_not(experiments) -> None:
    doc = analysed(experiments, "paper")
    assert doc["verdict"] == "diverges"
    assert max(j["rho_mean"]["lifted_norm_2"] for j in doc["joints"]) > 1e4
    assert doc["predicted_ratios"][0] > 10.0
    assert any("F2" in note for note in doc["notes"])
    untruncated = analysed(experiments, "paper_untruncated")
    for j in untruncated["joints"]:
        assert j["rho_mean"]["factor_max"] <= 1.0 + 1e-9
        assert j["rho_mean"]["bands_above_1_hz"] == []
    # ... but the per-joint factor does not see F2's tangential drift, and the prediction (the
    # design's own update on the linear loop) does: the first step makes the error 4.5 times
    # worse, as the simulation does (5.021 -> 22.61 mm, then the guard; SPEC F2).
    assert 4.0 < untruncated["predicted_ratios"][0] < 5.0


@pytest.mark.slow
def test_case1_with_encoder_and_filter_converges_then_diverges_above_about_40hz(
    experiments,
) -> None:
    doc = analysed(experiments, "case1")
    assert doc["verdict"].startswith("converges, then diverges above")
    for j in doc["joints"]:
        r = j["rho_mean"]
        assert r["factor_error_band"] < 0.3
        assert 30.0 < r["bands_above_1_hz"][0][0] < 45.0
        assert r["bands_above_1_hz"][0][1] > 450.0
        assert 1.15 < r["factor_max"] < 1.3  # F5: about 1.2x per iteration once at the floor
    assert doc["predicted_ratios"][0] < 0.35


def test_case5_noise_gain_matches_the_late_updates_within_1_5(experiments, standard_runs) -> None:
    doc = analysed(experiments, "case5")
    predicted = np.array([j["noise_rms_rad"] for j in doc["joints"]])
    with h5py.File(standard_runs["case5_fixed_rho030_noisy"], "r") as h5:
        groups = [h5["executions"][str(j)] for j in sorted(map(int, h5["executions"]))]
        updates = [g["r_next"][()] - g["r"][()] for g in groups]
    late = np.sqrt(np.mean(np.concatenate(updates[-3:]) ** 2, axis=0))  # updates 5, 6, 7
    assert 0.005 < predicted[2] < 0.01  # F8: joint 3 about 0.005-0.01 rad per iteration
    for i in (0, 1, 2, 4):  # the joints that move along the path
        assert 1 / 1.5 < late[i] / predicted[i] < 1.5, (i, late[i], predicted[i])
    # joint 4 stays near q = 0, at a count boundary: its reading changes count only as its small
    # motion grows, so the baseline's measurement error under-counts the late ones (1.9x)
    assert 1.0 < late[3] / predicted[3] < 2.5
    # joint 6 does not move: no update either way
    assert late[5] == 0.0 and predicted[5] < 1e-5
    for j in doc["joints"]:
        assert j["gain_scale"]["mean"] == pytest.approx(1.05, abs=1e-9)  # uniform 5 %


@pytest.mark.slow
def test_per_link_model_error_gives_a_range_of_gains_and_says_what_is_left_out(
    tmp_path: Path,
) -> None:
    robot = (CONFIGS / "robots/ra610_uncertain.toml").read_text()
    robot = robot.replace('urdf = "ra610.urdf"', f'urdf = "{CONFIGS}/robots/ra610.urdf"')
    (tmp_path / "per_link.toml").write_text(robot.replace('rule = "uniform"', 'rule = "per-link"'))
    text = (CONFIGS / "experiments/case5_fixed_rho030_noisy.toml").read_text()
    text = text.replace('"../', f'"{CONFIGS}/')
    text = text.replace(f'"{CONFIGS}/robots/ra610_uncertain.toml"', f'"{tmp_path}/per_link.toml"')
    (tmp_path / "exp.toml").write_text(text)
    result = runner.invoke(app, ["analyze", str(tmp_path / "exp.toml"), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    scales = [j["gain_scale"] for j in doc["joints"]]
    assert all(0.9 < s["min"] <= s["mean"] <= s["max"] < 1.1 for s in scales)
    assert any(s["max"] - s["min"] > 1e-3 for s in scales)
    assert any("couples the joints" in note for note in doc["notes"])
    assert any("worst of the mean, smallest and largest" in note for note in doc["notes"])


@pytest.mark.slow
def test_fuzzy_regulator_is_analysed_over_its_reachable_rho_range(experiments) -> None:
    doc = analysed(experiments, "case6")
    rho = doc["rho"]
    assert rho["rho_min"] == pytest.approx(1 / 6) and rho["rho_max"] == pytest.approx(5 / 6)
    assert rho["rho_min"] < rho["rho_mean"] < rho["rho_max"]
    j = doc["joints"][0]
    assert j["rho_min"]["factor_max"] > j["rho_mean"]["factor_max"] > j["rho_max"]["factor_max"]


@pytest.mark.slow
def test_analyze_prints_the_table_and_the_verdict_and_writes_the_plot(
    experiments, tmp_path: Path
) -> None:
    out = tmp_path / "fig" / "case1.png"
    result = runner.invoke(app, ["analyze", str(experiments["case1"]), "--plot", str(out)])
    assert result.exit_code == 0, result.output
    assert "verdict: converges, then diverges above 36 Hz" in result.output
    assert "joint_3" in result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["missing.toml"], "missing.toml"),
        (["EXP", "--plot", "out.pdf"], "--plot out.pdf: expected a .png file name"),
        (["EXP", "--window", "5"], "Invalid value for '--window'"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(experiments, args, message) -> None:
    args = [str(experiments["case1"]) if a == "EXP" else a for a in args]
    result = runner.invoke(app, ["analyze", *args])
    assert result.exit_code == 2
    assert message in result.output
    if "window" not in message:
        assert result.output.strip().count("\n") == 0
        assert result.output.startswith("error: ")


def test_bad_experiment_field_names_the_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    bad.write_text(text.replace('"../', f'"{CONFIGS}/').replace("rho = 0.25", "rho = 1.5"))
    result = runner.invoke(app, ["analyze", str(bad)])
    assert result.exit_code == 2
    assert "bad.toml" in result.output and "rho" in result.output


@pytest.mark.slow
def test_case1_for_20_iterations_converges_then_grows_by_the_predicted_factor_above_36hz(
    experiments, tmp_path: Path
) -> None:
    text = experiments["case1"].read_text().replace('"../', f'"{CONFIGS}/')
    long_run = tmp_path / "case1_20.toml"
    long_run.write_text(text.replace("iterations = 6", "iterations = 20"))
    result = runner.invoke(app, ["learn", str(long_run), "-o", str(tmp_path / "case1_20.h5")])
    assert result.exit_code == 0, result.output
    rms = _rms_per_execution(tmp_path / "case1_20.h5")
    best = int(np.argmin(rms[1:])) + 1
    assert 5 <= best <= 9 and rms[20] > 5 * rms[best]  # 0.01495 mm at 7, 0.1178 mm at 20
    # the measured error's content in 50-80 Hz grows per iteration by the predicted factor there
    doc = analysed(experiments, "case1")
    predicted = doc["joints"][0]["rho_mean"]["factor_max"]  # 1.24 at 63 Hz
    f = np.fft.rfftfreq(1792, TS)
    band = (f > 50.0) & (f < 80.0)
    with h5py.File(tmp_path / "case1_20.h5", "r") as h5:
        content = []
        for j in (10, 20):
            eps_p2 = h5["executions"][str(j)]["eps"][()][:, 1]
            content.append(np.linalg.norm(np.fft.rfft(eps_p2 - eps_p2.mean())[band]))
    growth = (content[1] / content[0]) ** (1 / 10)
    assert growth == pytest.approx(predicted, rel=0.05)


# --- the filtered design (issue 11) -----------------------------------------------------------


def analysed_file(file: Path) -> dict:
    return analysed({file.stem: file}, file.stem)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["case1_fixed_rho025_30", "case3_ilccfu_30", "case4_ilccfi_30"])
def test_the_filtered_design_is_predicted_to_converge_in_every_band_on_the_nominal_model(
    name: str,
) -> None:
    doc = analysed_file(CONFIGS / f"experiments/{name}.toml")
    assert doc["verdict"] == "converges monotonically", doc["verdict_detail"]
    for j in doc["joints"]:
        for r in (j["rho_min"], j["rho_mean"], j["rho_max"]):
            assert r["bands_above_1_hz"] == []  # |F|² weights the learning: nothing above 1
            assert r["lifted_norm_2"] <= 1.0 + 1e-9


@pytest.mark.slow
def test_with_5_percent_model_error_the_filtered_design_diverges_at_joint_4s_resonance() -> None:
    # The true loop's gains are 1.05 times the design's: joint 4's lightly damped resonance
    # (3.3 Hz, damping ratio 0.017) moves by 2.5 %, far more than its width, and the factor
    # exceeds 1 there (1.48 at rho = 0.3). Over one execution (1.8 s, shorter than the
    # resonance's time constant 2.9 s) the lifted matrix does not amplify (README).
    doc = analysed_file(CONFIGS / "experiments/case5_fixed_rho030_noisy_30.toml")
    assert doc["verdict"] == "converges, then diverges in 3.3–3.4 Hz", doc["verdict"]
    joint_4 = doc["joints"][3]["rho_mean"]
    assert 1.3 < joint_4["factor_max"] < 1.7 and 3.2 < joint_4["factor_max_hz"] < 3.45
    assert all(
        r["bands_above_1_hz"] == []
        for i, j in enumerate(doc["joints"])
        if i != 3
        for r in (j["rho_min"], j["rho_mean"], j["rho_max"])
    )
    assert joint_4["lifted_norm_2"] <= 1.0 + 1e-9


def test_the_frequency_grid_is_refined_at_a_resonance_narrower_than_its_spacing() -> None:
    from ilccf_cli.analysis import resonance_grid

    nominal = surrogate_loop(sampled_data_loop(KP, KD, TS))
    true = sampled_data_loop(KP * 1.05, KD * 1.05, TS)
    model = joint(true, nominal, j=3, n_e=None, measurement=FILTER_50HZ)
    coarse = np.linspace(0.0, np.pi, 2001)  # 0.25 Hz spacing
    fine = resonance_grid(coarse, [model])
    assert fine.size > coarse.size and np.all(np.diff(fine) > 0)
    # The peak is narrower than the even spacing: the refined grid finds its height, checked
    # against a grid of 0.0001 Hz spacing around the resonance.
    dense = 2.0 * np.pi * TS * np.linspace(3.0, 3.7, 7001)
    peak = model.factor(0.3, dense).max()
    assert model.factor(0.3, fine).max() == pytest.approx(peak, rel=1e-3)
    assert model.factor(0.3, coarse).max() < 0.92 * peak


# --- the predicted RMS of the filtered design (issue 21) -------------------------------------


def _predicted_against_run(experiment: Path, run_file: Path, *sets: str) -> np.ndarray:
    """Predicted / simulated − 1 of the measured RMS of every learning iteration."""
    args = ["analyze", str(experiment), "--json"]
    for item in sets:
        args += ["--set", item]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    predicted = np.array(json.loads(result.stdout)["predicted_rms_position_mm"])
    simulated = np.array(_rms_per_execution(run_file)[1:])
    assert predicted.shape == simulated.shape
    return predicted / simulated - 1.0


def _learnt(tmp_path: Path, experiment: Path, *sets: str) -> Path:
    out = tmp_path / "run.h5"
    args = ["learn", str(experiment), "-o", str(out)]
    for item in sets:
        args += ["--set", item]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    return out


CASE1_30 = CONFIGS / "experiments/case1_fixed_rho025_30.toml"


@pytest.mark.slow
def test_predicted_rms_of_case1_30_is_within_15_then_30_percent_of_the_run(standard_runs) -> None:
    # The linear chain stalled at 0.14 mm from iteration 5 on (10x the run at 30): it read zeros
    # beyond the last sample where the learner holds eps(T), and had no floor. The prediction of
    # the design's own update on the modelled loop and measurement follows the run to its floor.
    deviation = _predicted_against_run(CASE1_30, standard_runs["case1_fixed_rho025_30"])
    assert len(deviation) == 30
    assert np.abs(deviation[:5]).max() <= 0.15, deviation
    assert np.abs(deviation[5:]).max() <= 0.30, deviation


@pytest.mark.slow
def test_predicted_rms_of_case1_30_with_rho_0_4_is_within_15_then_30_percent(tmp_path) -> None:
    run_file = _learnt(tmp_path, CASE1_30, "regulator.rho=0.4")
    deviation = _predicted_against_run(CASE1_30, run_file, "regulator.rho=0.4")
    assert np.abs(deviation[:5]).max() <= 0.15, deviation
    assert np.abs(deviation[5:]).max() <= 0.30, deviation


@pytest.mark.slow
def test_predicted_rms_with_noise_and_5_percent_model_error_follows_case5_30(standard_runs):
    experiment = CONFIGS / "experiments/case5_fixed_rho030_noisy_30.toml"
    deviation = _predicted_against_run(experiment, standard_runs["case5_fixed_rho030_noisy_30"])
    assert np.abs(deviation[:5]).max() <= 0.15, deviation
    assert np.abs(deviation[5:]).max() <= 0.30, deviation


@pytest.mark.slow
def test_predicted_rms_of_the_filtered_design_on_the_ur5_follows_the_run(tmp_path) -> None:
    experiment = CONFIGS / "experiments/ur5_case1_fixed_rho025.toml"
    sets = ('learning.design="filtered"', "learning.iterations=10")
    run_file = _learnt(tmp_path, experiment, *sets)
    deviation = _predicted_against_run(experiment, run_file, *sets)
    assert len(deviation) == 10
    assert np.abs(deviation[:5]).max() <= 0.15, deviation
    assert np.abs(deviation[5:]).max() <= 0.30, deviation

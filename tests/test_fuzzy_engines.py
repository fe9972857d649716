"""Fuzzy inference: memberships, exact centroid, Mamdani (ILCCfi) and Sugeno (ILCCfu) regulators."""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate

from ilccf_cli.config._fuzzy import load_regulator
from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy import (
    Aggregation,
    FixedRegulator,
    IndependentFuzzyRegulator,
    MamdaniSystem,
    UnifiedFuzzyRegulator,
    active_sets,
    aggregated_set,
    centroid,
    centroid_on_grid,
    grid_firing,
    input_memberships,
    label_weights,
    output_memberships,
    uncovered_example,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "fuzzy"
PAPER_UNIVERSES = np.array([2.5e-5, 1.2e-3, 5.0e-5, 1.2e-3, 3.1e-4])
VS, S, M, L, VL = range(5)


@pytest.fixture(scope="module")
def ilccfi() -> IndependentFuzzyRegulator:
    regulator = load_regulator(CONFIGS / "ilccfi_paper.toml")
    assert isinstance(regulator, IndependentFuzzyRegulator)
    return regulator


@pytest.fixture(scope="module")
def ilccfu() -> UnifiedFuzzyRegulator:
    regulator = load_regulator(CONFIGS / "ilccfu_paper.toml")
    assert isinstance(regulator, UnifiedFuzzyRegulator)
    return regulator


def fractions_to_eps(fractions: np.ndarray, universes: np.ndarray = PAPER_UNIVERSES) -> np.ndarray:
    return np.atleast_2d(fractions) * universes


def one_hot(label: int, strength: float = 1.0) -> np.ndarray:
    w = np.zeros((1, 5))
    w[0, label] = strength
    return w


# --- membership functions --------------------------------------------------------------------


def test_input_memberships_partition_unity_with_at_most_two_active() -> None:
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-2.0, 2.0, 1000), np.linspace(0, 1, 9)])
    mu = input_memberships(x, 1.0)
    assert mu.shape == (x.size, 5)
    np.testing.assert_allclose(mu.sum(axis=1), 1.0, atol=1e-15)
    assert (np.count_nonzero(mu, axis=1) <= 2).all()
    assert (mu >= 0).all()


def test_input_memberships_peaks_and_clipping() -> None:
    mu = input_memberships(np.array([0.0, 0.25, 0.5, 0.75, 1.0, 3.0, -0.5]), 1.0)
    np.testing.assert_array_equal(mu[:5], np.eye(5))
    np.testing.assert_array_equal(mu[5], [0, 0, 0, 0, 1])  # clipped to u_max
    np.testing.assert_array_equal(mu[6], [0, 0, 1, 0, 0])  # |x| is used


def test_input_memberships_scale_with_universe() -> None:
    np.testing.assert_allclose(
        input_memberships(np.array([0.3e-3]), 1.2e-3), [[0, 1, 0, 0, 0]], atol=1e-15
    )


def test_active_sets_matches_vectorised_memberships() -> None:
    rng = np.random.default_rng(2)
    for x in np.concatenate([rng.uniform(-3e-4, 3e-4, 200), [0.0, 3.1e-4, 1.0]]):
        i, f = active_sets(float(x), 3.1e-4)
        expected = np.zeros(5)
        expected[i] += 1.0 - f
        expected[i + 1] += f
        np.testing.assert_allclose(
            expected, input_memberships(np.array([x]), 3.1e-4)[0], atol=1e-12
        )


def test_active_sets_rejects_nan() -> None:
    with pytest.raises(InputError, match="NaN"):
        active_sets(float("nan"), 1.0)


def test_output_memberships_peaks_and_feet() -> None:
    mu = output_memberships(np.array([0.1, 0.3, 0.5, 0.7, 0.9, 0.2, -0.1, 1.1]), 0.1, 0.9)
    np.testing.assert_allclose(mu[:5], np.eye(5), atol=1e-15)
    np.testing.assert_allclose(mu[5], [0.5, 0.5, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(mu[6:], 0.0, atol=1e-15)  # feet one spacing (0.2) outside


# --- exact centroid --------------------------------------------------------------------------


@pytest.mark.parametrize("aggregation", ["max", "sum"])
def test_centroid_lone_sets_by_hand(aggregation: Aggregation) -> None:
    # A lone VS: the triangle 0.1..0.3 clipped at 0.1 is a right triangle, centroid 0.1 + 0.2/3.
    assert centroid(one_hot(VS), 0.1, 0.9, aggregation)[0] == pytest.approx(1 / 6, abs=1e-15)
    assert centroid(one_hot(VL), 0.1, 0.9, aggregation)[0] == pytest.approx(5 / 6, abs=1e-15)
    assert centroid(one_hot(M), 0.1, 0.9, aggregation)[0] == pytest.approx(0.5, abs=1e-15)
    # Scaling the only set does not move its centroid (product implication).
    assert centroid(one_hot(S, 0.3), 0.1, 0.9, aggregation)[0] == pytest.approx(0.3, abs=1e-15)


def test_centroid_two_sets_equal_strength_by_hand_max_and_sum_differ() -> None:
    # W_L = W_VL = 1/2. With s = (rho - c_k) / h, h = 0.2:
    # max: on [0.5, 0.7] mu = s/2; on [0.7, 0.9] mu = max((1-s)/2, s/2), crossing at s = 1/2.
    #   area/h = 1/4 + 3/8 = 5/8; moment/h = (0.5/4 + 0.2/6) + (0.7 * 3/8 + 0.2 * 3/16) = 11/24
    #   centroid = (11/24) / (5/8) = 11/15.
    # sum: on [0.7, 0.9] mu = 1/2 (the two halves add up).
    #   area/h = 1/4 + 1/2 = 3/4; moment/h = 19/120 + (0.7/2 + 0.2/4) = 67/120
    #   centroid = 67/90.
    w = np.array([[0, 0, 0, 0.5, 0.5]])
    assert centroid(w, 0.1, 0.9, "max")[0] == pytest.approx(float(Fraction(11, 15)), abs=1e-15)
    assert centroid(w, 0.1, 0.9, "sum")[0] == pytest.approx(float(Fraction(67, 90)), abs=1e-15)


def test_centroid_empty_set_gives_rho_max() -> None:
    assert centroid(np.zeros((1, 5)), 0.1, 0.9)[0] == 0.9


@pytest.mark.slow
@pytest.mark.parametrize("aggregation", ["max", "sum"])
def test_exact_centroid_matches_fine_grid_for_random_weights(aggregation: Aggregation) -> None:
    rng = np.random.default_rng(3)
    w = rng.uniform(0, 1, (12, 5)) * (rng.uniform(size=(12, 5)) < 0.6)
    w[w.sum(axis=1) == 0, 2] = 0.4
    exact = centroid(w, 0.1, 0.9, aggregation)
    grid = centroid_on_grid(w, 0.1, 0.9, aggregation, n_points=2_000_001)
    np.testing.assert_allclose(exact, grid, rtol=0, atol=1e-9)


@pytest.mark.parametrize("aggregation", ["max", "sum"])
def test_exact_centroid_matches_quad_on_rule_firing(aggregation: Aggregation) -> None:
    # Weights as the position grid produces them for random inputs; quad with breakpoints at
    # every corner and crossing integrates the piecewise-linear set to ~1e-14.
    regulator = load_regulator(CONFIGS / "ilccfi_paper.toml")
    assert isinstance(regulator, IndependentFuzzyRegulator)
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, (8, 2))
    firing = grid_firing([input_memberships(x[:, 0], 1.0), input_memberships(x[:, 1], 1.0)])
    weights = label_weights(firing, regulator.position.consequents, aggregation)
    exact = centroid(weights, 0.1, 0.9, aggregation)
    peaks = 0.1 + 0.2 * np.arange(5)
    for w, rho in zip(weights, exact, strict=True):
        crossings = [
            p + 0.2 * w[k] / (w[k] + w[k + 1])
            for k, p in enumerate(peaks[:-1])
            if w[k] + w[k + 1] > 0
        ]
        points = sorted(set(peaks.tolist() + crossings))

        def mu(r: float, w: np.ndarray = w) -> float:
            return float(aggregated_set(np.array([r]), w[None], 0.1, 0.9, aggregation)[0, 0])

        area = integrate.quad(mu, 0.1, 0.9, points=points, epsabs=1e-14, limit=200)[0]
        moment = integrate.quad(
            lambda r: r * mu(r), 0.1, 0.9, points=points, epsabs=1e-14, limit=200
        )[0]
        assert rho == pytest.approx(moment / area, abs=1e-12)


def test_label_weights_max_and_sum() -> None:
    firing = np.array([[0.2, 0.3, 0.5]])
    consequents = np.array([VL, VL, M])
    np.testing.assert_allclose(label_weights(firing, consequents, "max"), [[0, 0, 0.5, 0, 0.3]])
    np.testing.assert_allclose(label_weights(firing, consequents, "sum"), [[0, 0, 0.5, 0, 0.5]])


def test_unknown_aggregation_is_rejected() -> None:
    with pytest.raises(InputError, match="unknown aggregation 'min'; allowed: max, sum"):
        centroid(np.ones((1, 5)), 0.1, 0.9, "min")  # type: ignore[arg-type]


# --- ILCCfi ----------------------------------------------------------------------------------


def test_ilccfi_theta_layout_and_hand_values(ilccfi: IndependentFuzzyRegulator) -> None:
    eps = fractions_to_eps(np.array([[0, 0, 0, 0, 0], [1, 1, 1, 1, 1], [0, 0, 0.5, 0.5, 0.5]]))
    out = ilccfi.evaluate(eps)
    assert out.theta.shape == (3, 5)
    np.testing.assert_allclose(out.theta[0], 5 / 6, atol=1e-15)  # VS,VS -> VL everywhere
    np.testing.assert_allclose(out.theta[1], 1 / 6, atol=1e-15)  # VL,VL -> VS everywhere
    # position (VS,VS) -> VL; orientation (M,M) -> M; q6 M -> M.
    np.testing.assert_allclose(out.theta[2], [5 / 6, 5 / 6, 0.5, 0.5, 0.5], atol=1e-15)
    assert out.firing is not None and out.firing.shape == (3, 55)
    assert not out.fallback.any()
    assert len(ilccfi.rule_names) == 55
    assert ilccfi.rule_names[1] == "position[VS,S]"
    assert ilccfi.rule_names[25] == "orientation[VS,VS]"
    assert ilccfi.rule_names[-1] == "q6[VL]"


def test_ilccfi_two_rules_at_equal_strength_by_hand(ilccfi: IndependentFuzzyRegulator) -> None:
    # eps_q6 halfway between VS and S: rules VS -> VL and S -> L at 1/2 each (see the centroid
    # test above): 11/15 with max, 67/90 with sum.
    eps = fractions_to_eps(np.array([0, 0, 0, 0, 0.125]))
    assert ilccfi.evaluate(eps).theta[0, 4] == pytest.approx(11 / 15, abs=1e-15)
    summed = dataclasses.replace(ilccfi, aggregation="sum")
    assert summed.evaluate(eps).theta[0, 4] == pytest.approx(67 / 90, abs=1e-15)


def test_ilccfi_max_and_sum_differ_where_rules_overlap(ilccfi: IndependentFuzzyRegulator) -> None:
    summed = dataclasses.replace(ilccfi, aggregation="sum")
    overlap = fractions_to_eps(np.array([0.3, 0.6, 0.1, 0.4, 0.6]))
    peak = fractions_to_eps(np.array([0.25, 0.5, 0.75, 1.0, 0.5]))  # one rule per system
    diff = np.abs(ilccfi.evaluate(overlap).theta - summed.evaluate(overlap).theta)
    assert (diff > 1e-3).all()
    np.testing.assert_allclose(ilccfi.evaluate(peak).theta, summed.evaluate(peak).theta, atol=1e-15)


def test_ilccfi_firing_is_product_of_memberships(ilccfi: IndependentFuzzyRegulator) -> None:
    eps = fractions_to_eps(np.array([0.125, 0.375, 0, 0, 0]))
    firing = ilccfi.evaluate(eps).firing
    assert firing is not None
    names = ilccfi.rule_names
    strengths = {names[k]: firing[0, k] for k in range(25) if firing[0, k] > 0}
    assert strengths == pytest.approx(
        {
            "position[VS,S]": 0.25,
            "position[VS,M]": 0.25,
            "position[S,S]": 0.25,
            "position[S,M]": 0.25,
        }
    )
    np.testing.assert_allclose(firing.sum(axis=1), 3.0)  # each system's strengths sum to 1


def test_ilccfi_rho_q6_non_increasing(ilccfi: IndependentFuzzyRegulator) -> None:
    eps = np.zeros((2001, 5))
    eps[:, 4] = np.linspace(0, 1.2, 2001) * PAPER_UNIVERSES[4]
    rho = ilccfi.evaluate(eps).theta[:, 4]
    assert (np.diff(rho) <= 1e-15).all()
    assert rho[0] == pytest.approx(5 / 6) and rho[-1] == pytest.approx(1 / 6)


@pytest.mark.parametrize(("k1", "k2", "column"), [(0, 1, 0), (2, 3, 2)])
@pytest.mark.parametrize("aggregation", ["max", "sum"])
def test_ilccfi_two_input_surfaces_monotone_between_5_6_and_1_6(
    ilccfi: IndependentFuzzyRegulator, k1: int, k2: int, column: int, aggregation: Aggregation
) -> None:
    regulator = dataclasses.replace(ilccfi, aggregation=aggregation)
    g = np.linspace(0, 1, 81)
    f1, f2 = np.meshgrid(g, g, indexing="ij")
    eps = np.zeros((*f1.shape, 5))
    eps[..., k1] = f1 * PAPER_UNIVERSES[k1]
    eps[..., k2] = f2 * PAPER_UNIVERSES[k2]
    rho = regulator.evaluate(eps.reshape(-1, 5)).theta[:, column].reshape(f1.shape)
    # Tables 1 and 2 are non-increasing along rows and columns, so is rho.
    assert (np.diff(rho, axis=0) <= 1e-12).all()
    assert (np.diff(rho, axis=1) <= 1e-12).all()
    assert rho[0, 0] == pytest.approx(5 / 6, abs=1e-14)  # the highest value
    assert rho.max() == pytest.approx(5 / 6, abs=1e-14)
    assert rho[-1, -1] == pytest.approx(1 / 6, abs=1e-14)  # the lowest
    assert rho.min() == pytest.approx(1 / 6, abs=1e-14)


def test_ilccfi_orientation_highest_only_at_origin(ilccfi: IndependentFuzzyRegulator) -> None:
    # Table 2 has VL only at (VS, VS); Table 1 also at (VS, S) and (S, VS).
    small = fractions_to_eps(np.array([[0, 0.25, 0, 0.25, 0], [0.25, 0, 0.25, 0, 0]]))
    theta = ilccfi.evaluate(small).theta
    np.testing.assert_allclose(theta[:, 0], 5 / 6, atol=1e-15)
    np.testing.assert_allclose(theta[:, 2], 0.7, atol=1e-15)  # lone L


def test_ilccfi_clips_and_uses_absolute_value(ilccfi: IndependentFuzzyRegulator) -> None:
    eps = fractions_to_eps(
        np.array([[0.3, -0.6, 0.2, 0.9, -0.4], [-0.3, 0.6, -0.2, -0.9, 0.4], [5, 5, 5, 5, 5]])
    )
    theta = ilccfi.evaluate(eps).theta
    np.testing.assert_array_equal(theta[0], theta[1])
    np.testing.assert_allclose(theta[2], 1 / 6, atol=1e-15)


# --- ILCCfu ----------------------------------------------------------------------------------


def test_ilccfu_weights_by_hand(ilccfu: UnifiedFuzzyRegulator) -> None:
    # eps_p1 = eps_p2 = max/8 (VS 1/2, S 1/2), orientation 0 (VS 1), eps_q6 = 3 max/8 (S, M 1/2).
    # Rule 8 (p S,S -> L): 1/4; rule 10 (q6 S -> L): 1/2; rule 7 (q6 M -> M): 1/2; rule 11 needs
    # q6 VS: 0. rho = (0.25 * 0.7 + 0.5 * 0.7 + 0.5 * 0.5) / 1.25 = 0.62.
    out = ilccfu.evaluate(fractions_to_eps(np.array([0.125, 0.125, 0, 0, 0.375])))
    assert out.firing is not None
    expected = np.zeros(11)
    expected[[6, 7, 9]] = [0.5, 0.25, 0.5]
    np.testing.assert_allclose(out.firing[0], expected, atol=1e-15)
    np.testing.assert_allclose(out.theta[0], 0.62, atol=1e-15)
    assert not out.fallback[0]
    assert ilccfu.rule_names == tuple(f"unified[{n}]" for n in range(1, 12))


def test_ilccfu_extremes(ilccfu: UnifiedFuzzyRegulator) -> None:
    out = ilccfu.evaluate(fractions_to_eps(np.array([[0, 0, 0, 0, 0], [1, 1, 1, 1, 1]])))
    np.testing.assert_allclose(out.theta[0], 0.9, atol=1e-15)  # rule 11 alone -> VL = 0.9
    np.testing.assert_allclose(out.theta[1], 0.1, atol=1e-15)  # rule 1 alone -> VS = 0.1
    assert not out.fallback.any()


def test_ilccfu_fallback_where_no_rule_fires(ilccfu: UnifiedFuzzyRegulator) -> None:
    eps = fractions_to_eps(np.array([[1, 0, 1, 0, 0], [0.5, 0.5, 0.5, 0.5, 0.5]]))
    out = ilccfu.evaluate(eps)
    assert out.firing is not None
    np.testing.assert_array_equal(out.fallback, [True, False])
    np.testing.assert_array_equal(out.firing[0], 0.0)
    np.testing.assert_array_equal(out.theta[0], 0.9)
    theta, fallback = ilccfu.evaluate_one(eps[0])
    assert fallback and theta == (0.9,) * 5


def test_uncovered_example_falls_back(ilccfu: UnifiedFuzzyRegulator) -> None:
    example = uncovered_example(ilccfu.rules)
    assert example is not None
    out = ilccfu.evaluate(fractions_to_eps(example))
    assert out.fallback[0]


def test_fixed_regulator() -> None:
    regulator = FixedRegulator(0.25)
    out = regulator.evaluate(np.ones((4, 5)))
    np.testing.assert_array_equal(out.theta, 0.25)
    assert out.firing is None and not out.fallback.any()
    assert regulator.evaluate_one([1, 2, 3, 4, 5]) == ((0.25,) * 5, False)
    assert regulator.with_universes(np.ones(5)) is regulator
    assert regulator.rule_names == () and regulator.universes is None
    with pytest.raises(InputError, match=r"rho must be in \(0, 1\); found 1.5"):
        FixedRegulator(1.5)


# --- batch, single-sample path, universes ----------------------------------------------------


def random_eps(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    fractions = rng.uniform(-1.3, 1.3, (n, 5))
    fractions[rng.uniform(size=(n, 5)) < 0.1] = 0.0  # exact peaks and boundaries too
    fractions[rng.uniform(size=(n, 5)) < 0.05] = 0.25
    return fractions * PAPER_UNIVERSES


@pytest.mark.parametrize("name", ["ilccfi", "ilccfu", "ilccfi-sum"])
def test_batch_equals_row_by_row_and_single_sample_path(
    name: str, request: pytest.FixtureRequest
) -> None:
    base = request.getfixturevalue(name.split("-")[0])
    regulator = dataclasses.replace(base, aggregation="sum") if name.endswith("sum") else base
    eps = random_eps(500, seed=5)
    batch = regulator.evaluate(eps)
    for k in range(0, 500, 7):
        row = regulator.evaluate(eps[k : k + 1])
        np.testing.assert_allclose(row.theta[0], batch.theta[k], rtol=0, atol=1e-15)
        assert row.fallback[0] == batch.fallback[k]
    one = [regulator.evaluate_one(e) for e in eps]
    np.testing.assert_allclose([t for t, _ in one], batch.theta, rtol=0, atol=1e-14)
    np.testing.assert_array_equal([f for _, f in one], batch.fallback)
    # Plain Python sequences work as well as array rows.
    assert regulator.evaluate_one(eps[3].tolist()) == one[3]


def test_mamdani_system_single_matches_batch_for_one_input() -> None:
    regulator = load_regulator(CONFIGS / "ilccfi_paper.toml")
    assert isinstance(regulator, IndependentFuzzyRegulator)
    system = MamdaniSystem(regulator.q6, aggregation="sum")
    x = np.linspace(-1.5, 1.5, 301)[:, None]
    rho, _ = system.evaluate(x, [1.0])
    np.testing.assert_allclose([system.evaluate_one([v], [1.0]) for v in x[:, 0]], rho, atol=1e-14)


def test_baseline_universes_must_be_set_first(tmp_path: Path) -> None:
    text = (CONFIGS / "ilccfu_paper.toml").read_text()
    start = text.index("[universes]")
    end = text.index("[output]")
    config = tmp_path / "u.toml"
    config.write_text(text[:start] + 'universes = "baseline"\n' + text[end:])
    (tmp_path / "unified.txt").write_text((CONFIGS / "unified.txt").read_text())
    regulator = load_regulator(config)
    assert regulator.universes is None
    with pytest.raises(InputError, match="universes are not set"):
        regulator.evaluate(np.zeros((1, 5)))
    with pytest.raises(InputError, match="universes are not set"):
        regulator.evaluate_one([0.0] * 5)
    ready = regulator.with_universes(PAPER_UNIVERSES)
    np.testing.assert_array_equal(ready.universes, PAPER_UNIVERSES)
    assert ready.evaluate(np.zeros((1, 5))).theta[0, 0] == pytest.approx(0.9)
    assert regulator.universes is None  # with_universes returns a copy


@pytest.mark.parametrize(
    ("universes", "message"),
    [
        (np.ones(4), r"expected 5 values .* found shape \(4,\)"),
        (np.array([1, 1, 0, 1, 1.0]), "eps_o1 must be a finite number > 0; found 0.0"),
        (np.array([1, 1, 1, np.inf, 1.0]), "eps_o2 must be a finite number > 0; found inf"),
    ],
)
def test_with_universes_rejects_bad_values(
    ilccfi: IndependentFuzzyRegulator, universes: np.ndarray, message: str
) -> None:
    with pytest.raises(InputError, match=message):
        ilccfi.with_universes(universes)


def test_evaluate_rejects_bad_shapes_and_nan(ilccfi: IndependentFuzzyRegulator) -> None:
    with pytest.raises(InputError, match=r"expected shape \(N, 5\); found \(5,\)"):
        ilccfi.evaluate(np.zeros(5))
    eps = np.zeros((3, 5))
    eps[2, 3] = np.nan
    with pytest.raises(InputError, match=r"eps\[2, 3\] \(eps_o2\) is NaN"):
        ilccfi.evaluate(eps)
    with pytest.raises(InputError, match=r"eps\[0, 3\] \(eps_o2\) is NaN"):
        ilccfi.evaluate_one(eps[2])
    with pytest.raises(InputError, match="expected 5 values; found 4"):
        ilccfi.evaluate_one([0.0] * 4)


def test_output_range_is_configurable(ilccfi: IndependentFuzzyRegulator) -> None:
    narrow = dataclasses.replace(ilccfi, rho_min=0.2, rho_max=0.6)
    theta = narrow.evaluate(np.zeros((1, 5))).theta
    np.testing.assert_allclose(theta, 0.6 - 0.1 / 3, atol=1e-15)  # lone VL: rho_max - h/3
    with pytest.raises(InputError, match=r"0 < rho_min < rho_max < 1; found \[0.6, 0.2\]"):
        dataclasses.replace(ilccfi, rho_min=0.6, rho_max=0.2)


def reference_centroid_one(w: list[float], c0: float, h: float, use_max: bool) -> float:
    """The scalar centroid as written before issue 13 (every segment by the general formula)."""
    area = 0.0
    moment = 0.0
    ck = c0
    for k in range(4):
        a, b = w[k], w[k + 1]
        ab = a + b
        if ab > 0.0:
            if use_max:
                s = a / ab
                s2 = s * s
                s3 = s2 * s
                part = a * (s - 0.5 * s2) + 0.5 * b * (1.0 - s2)
                first = a * (0.5 * s2 - s3 / 3.0) + b * (1.0 - s3) / 3.0
            else:
                part = 0.5 * ab
                first = a / 6.0 + b / 3.0
            area += part
            moment += ck * part + h * first
        ck += h
    return moment / area if area > 0.0 else c0 + 4 * h


@pytest.mark.parametrize("aggregation", ["max", "sum"])
def test_online_mamdani_equals_the_general_formula_bit_for_bit(
    ilccfi: IndependentFuzzyRegulator, aggregation: Aggregation
) -> None:
    # The online path takes shortcuts (a cell's consequents from a table, closed forms for a
    # segment with a zero end); they must not change a bit against the plain computation.
    rng = np.random.default_rng(11)
    system = MamdaniSystem(ilccfi.position, 0.1, 0.9, aggregation)
    h = 0.8 / 4
    x = rng.uniform(0.0, 1.2, (4000, 2))
    x[::5] = rng.integers(0, 5, (800, 2)) / 4  # on the peaks: zero memberships
    table = ilccfi.position.table
    for x1, x2 in x.tolist():
        w = [0.0] * 5
        (i, f), (j, g) = active_sets(x1, 1.0), active_sets(x2, 1.0)
        for label, strength in (
            (table[i, j], (1.0 - f) * (1.0 - g)),
            (table[i, j + 1], (1.0 - f) * g),
            (table[i + 1, j], f * (1.0 - g)),
            (table[i + 1, j + 1], f * g),
        ):
            if aggregation == "max":
                w[label] = max(w[label], strength)
            else:
                w[label] += strength
        expected = reference_centroid_one(w, 0.1, h, aggregation == "max")
        assert system.evaluate_one([x1, x2], [1.0, 1.0]) == expected


def test_online_sugeno_equals_the_sum_over_all_rules_bit_for_bit(
    ilccfu: UnifiedFuzzyRegulator,
) -> None:
    # evaluate_one sums only the rules that can fire in the inputs' cell; the others would add
    # exactly 0, so the result must equal the sum over all rules to the bit.
    rng = np.random.default_rng(12)
    system = ilccfu.with_universes(np.ones(5))._system
    ante = ilccfu.rules.antecedents
    constants = system.constants.tolist()
    x = rng.uniform(0.0, 1.2, (4000, 5))
    x[::5] = rng.integers(0, 5, (800, 5)) / 4
    for row in x.tolist():
        mu = [[0.0] * 5 for _ in range(5)]
        for k, v in enumerate(row):
            i, f = active_sets(v, 1.0)
            mu[k][i], mu[k][i + 1] = 1.0 - f, f
        num = den = 0.0
        for labels, c in zip(ante.tolist(), constants, strict=True):
            w = 1.0
            for i, label in enumerate(labels):
                if label >= 0:
                    w *= mu[i][label]
            num += w * c
            den += w
        expected = (0.9, True) if den == 0.0 else (num / den, False)
        assert system.evaluate_one(row, [1.0] * 5) == expected

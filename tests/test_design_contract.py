"""The one contract every registered design and every registered plant must pass.

Like scikit-learn's ``check_estimator``: each design of :data:`ilccf_cli.designs.DESIGNS` is
built from its default config on Case 1's path and asked every question of the Design protocol;
each plant of :data:`ilccf_cli.plant.PLANTS` runs an execution under the servo and is held to
the reference plant's signals. A new design or engine is tested by being registered.
"""

from __future__ import annotations

import numpy as np
import pytest

from ilccf_cli.config import load_experiment
from ilccf_cli.designs import DESIGNS, Design, LearningStep, make_design
from ilccf_cli.experiment import measured_errors
from ilccf_cli.plant import PLANTS, IdealMeasurement, PinocchioPlant, PlantResponse, make_plant
from ilccf_cli.scenario import Scenario, build_scenario

from .conftest import CONFIGS


def _learning_config(name: str):
    from pydantic import TypeAdapter

    from ilccf_cli.config._learning_models import Learning

    return TypeAdapter(Learning).validate_python({"design": name})


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return build_scenario(load_experiment(CONFIGS / "experiments" / "case1_fixed_rho025.toml"))


def _step(scenario: Scenario, design: Design, rho: float = 0.3) -> LearningStep:
    """A learning step from a slightly perturbed execution of the desired path (no plant)."""
    rng = np.random.default_rng(0)
    q = scenario.path.q
    y = q + 1e-5 * rng.standard_normal(q.shape)
    eps, J, _, _ = measured_errors(scenario, y, design.tangential)
    theta = np.full(eps.shape, rho) if design.per_sample else None
    if theta is not None and design.tangential:
        theta[:, -1] = 1.0
    return LearningStep(q, q[:-1].copy(), y, eps, J, theta)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(DESIGNS))
def test_every_registered_design_answers_the_design_protocol(name: str, scenario: Scenario) -> None:
    design = make_design(_learning_config(name), scenario)
    assert isinstance(design, Design), name  # every attribute and method of the protocol
    assert design.name == name
    T, m = scenario.path.samples, scenario.true_robot.m
    assert design.components == m - 1 + (1 if design.tangential else 0)
    assert design.analysis in ("per-joint", "iteration-matrix")
    assert design.n_e is None or (isinstance(design.n_e, int) and design.n_e >= 1)
    # the update: r_{j+1} (T, m), finite, and the same for the same data (no hidden state)
    step = _step(scenario, design)
    r1 = design.update(step)
    r2 = design.update(step)
    assert r1.shape == (T, m) and np.all(np.isfinite(r1))
    assert r1.tobytes() == r2.tobytes(), f"{name}: a second update of the same data differs"
    assert not np.array_equal(r1, step.r), f"{name}: an error of 1e-5 rad learnt nothing"
    # the analysis questions
    for joint in range(m):
        extra, robustness = design.analysis_filters(joint)
        for op in (extra, robustness, design.learning_filter(joint)):
            if op is not None:
                assert np.all(np.isfinite(op.response(np.linspace(0.0, np.pi, 5))))
    e = design.learnt_error(scenario, step.y, step.eps, step.J)
    assert e.shape == (T, m) and np.all(np.isfinite(e))
    rho = design.fixed_rho
    assert rho is None or 0.0 <= rho < 1.0 + 1e-12
    # the noise response: linear in the noise (zero noise, zero update), or not defined
    _, J_d, _, _ = measured_errors(scenario, scenario.path.q, design.tangential)
    noise = 1e-6 * np.random.default_rng(1).standard_normal(scenario.path.q.shape)
    if design.analysis == "per-joint":
        dr = design.noise_response(scenario, noise, J_d, 0.3)
        zero = design.noise_response(scenario, np.zeros_like(noise), J_d, 0.3)
        double = design.noise_response(scenario, 2.0 * noise, J_d, 0.3)
        assert dr.shape == (T, m) and np.all(zero == 0.0)
        np.testing.assert_allclose(double, 2.0 * dr, rtol=1e-9, atol=1e-18)
    else:
        with pytest.raises(TypeError):
            design.noise_response(scenario, noise, J_d, 0.3)
    # the timed work: per-sample designs step their learner, between-execution ones have none
    learner = design.timed_learner()
    assert (learner is None) == (not design.per_sample)
    if learner is not None:
        learner.reset()
        k = 0
        out = learner.step(step.eps[k], step.J[k], step.theta[k])
        assert out is None or (out.shape == (m,) and np.all(np.isfinite(out)))


@pytest.mark.slow
@pytest.mark.parametrize("engine", sorted(PLANTS))
def test_every_registered_plant_runs_an_execution_like_the_reference(
    engine: str, scenario: Scenario
) -> None:
    plant = make_plant(scenario, 1, engine)
    path = scenario.path
    T, m = path.samples, scenario.true_robot.m
    r = path.q[:T] + 1e-4  # a command off the path: the servo has work to do
    q0, v0 = path.q[0].copy(), np.zeros(m)
    measurement = IdealMeasurement()
    measurement.reset(q0, v0, T)
    seen: list[int] = []
    response = plant.run(r, q0, v0, measurement, seen.append)
    assert isinstance(response, PlantResponse)
    assert response.q.shape == response.qdot.shape == response.y.shape == (T + 1, m)
    assert response.tau.shape == response.tau_demand.shape == (T, m)
    assert np.array_equal(response.q[0], q0) and np.array_equal(response.qdot[0], v0)
    assert seen == list(range(64, T + 1, 64))
    reference = PinocchioPlant(
        scenario.true_robot,
        scenario.nominal_robot,
        scenario.kp,
        scenario.kd,
        scenario.ts,
        scenario.servo_ticks,
    )
    measurement.reset(q0, v0, T)
    expected = reference.run_reference(r, q0, v0, measurement)
    # another engine integrates differently: its joints must agree to well below the errors
    # the learning sees (1e-6 rad); the pinocchio plant agrees bit for bit
    tol = 0.0 if engine == "pinocchio" else 1e-6
    np.testing.assert_allclose(response.q, expected.q, rtol=0.0, atol=tol)
    np.testing.assert_allclose(response.tau_demand, expected.tau_demand, rtol=1e-6 if tol else 0.0)


def test_make_plant_names_the_known_engines_for_an_unknown_one(scenario: Scenario) -> None:
    with pytest.raises(ValueError, match="'pinocchio'"):
        make_plant(scenario, 1, "no-such-engine")

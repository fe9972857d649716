"""Turn a loaded experiment into everything a run needs; shared by validate, learn and timing.

Preparing checks every part of an experiment that can be wrong (robot, path, regulator and its
rule tables, learning design, measurement), so that `learn` can prepare all experiments it is given
before the first one starts and `validate` reports what `learn` would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilccf_cli.config import LoadedExperiment, resolve
from ilccf_cli.config._fuzzy import load_regulator
from ilccf_cli.config._models import FilteredDesign, FuzzyRegulatorRef
from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy import FixedRegulator, Regulator
from ilccf_cli.simulation import Scenario, build_scenario
from ilccf_cli.simulation._analysis import component_floor, measurement_floor_mm, universe_floor
from ilccf_cli.simulation._measurement import Measurement, build_measurement
from ilccf_cli.simulation._run import Design, RunSettings, make_design


@dataclass
class Prepared:
    """An experiment ready to run."""

    loaded: LoadedExperiment
    scenario: Scenario
    design: Design
    regulator: Regulator
    universes_from_baseline: bool
    floor_mm: float

    def measurement(self) -> Measurement:
        """A fresh measurement stage (its noise generator starts at the experiment's seed)."""
        config, scenario = self.loaded.config, self.scenario
        return build_measurement(
            config.measurement,
            scenario.true_robot.m,
            scenario.ts,
            scenario.servo_ticks,
            config.seed,
        )

    def settings(self, executions: int, learn: bool) -> RunSettings:
        """Run settings for ``executions`` executions, learning or not."""
        config = self.loaded.config
        return RunSettings(
            executions=executions,
            learn=learn,
            start=config.learning.start,
            substeps=config.simulation.substeps,
            guard=config.guard,
            universes_from_baseline=self.universes_from_baseline,
            local_divergence_factor=config.analysis.local_divergence_factor,
            floor_mm=max(config.analysis.floor_mm, self.floor_mm),
            universe_floor=universe_floor(config.measurement, self.scenario),
        )


def _regulator(loaded: LoadedExperiment) -> tuple[Regulator, bool]:
    """The experiment's regulator and whether its universes come from the baseline execution."""
    ref = loaded.config.regulator
    if ref.kind == "fixed":
        return FixedRegulator(ref.rho), False
    # The regulator file and its rule tables go into loaded.texts, stored with the run.
    regulator = load_regulator(resolve(loaded.file, ref.file), texts=loaded.texts)
    from_baseline = ref.universes == "baseline" or (
        ref.universes == "file" and regulator.universes is None
    )
    return regulator, from_baseline


def _check_filter(loaded: LoadedExperiment, scenario: Scenario) -> None:
    measurement = loaded.config.measurement
    rates = {"learning": 1.0 / scenario.ts, "servo": scenario.servo_ticks / scenario.ts}
    for signal, rate in rates.items():
        stages = measurement.learning if signal == "learning" else measurement.servo
        if "filter" in stages and not measurement.filter.cutoff_hz < rate / 2.0:
            where = loaded.line_of(loaded.file, ("measurement", "filter", "cutoff_hz"))
            raise InputError(
                f"{where}: field 'measurement.filter.cutoff_hz': expected a cutoff below the "
                f"Nyquist frequency {rate / 2.0:g} Hz of the {signal} signal, found "
                f"{measurement.filter.cutoff_hz:g} Hz"
            )


def _floor_universes(loaded: LoadedExperiment, regulator: Regulator, floor: object) -> Regulator:
    """The regulator with universes ``floor_factor`` times the floor of each component."""
    ref = loaded.config.regulator
    components = np.asarray(floor, dtype=float)
    if not np.all(components > 0.0):
        where = loaded.line_of(loaded.file, ("regulator", "universes"))
        raise InputError(
            f"{where}: field 'regulator.universes': 'floor' needs a learning measurement with "
            f"quantization or noise (a floor above zero for every component), found floors "
            f"{components.tolist()}"
        )
    factor = ref.floor_factor if isinstance(ref, FuzzyRegulatorRef) else 1.0
    return regulator.with_universes(factor * components)


def prepare(loaded: LoadedExperiment) -> Prepared:
    """Build robots, path, design, regulator and measurement floor; InputError if any fails."""
    scenario = build_scenario(loaded)
    _check_filter(loaded, scenario)
    regulator, from_baseline = _regulator(loaded)
    config = loaded.config
    components = None
    needs_floor = isinstance(config.learning, FilteredDesign) and config.learning.dead_zone > 0.0
    floor_universes = isinstance(config.regulator, FuzzyRegulatorRef) and (
        config.regulator.universes == "floor"
    )
    if needs_floor or floor_universes:
        components = component_floor(config.measurement, scenario, config.seed)
    if floor_universes:
        regulator = _floor_universes(loaded, regulator, components)
        from_baseline = False
    design = make_design(config.learning, scenario, config.measurement, components)
    floor = measurement_floor_mm(loaded.config.measurement, scenario, loaded.config.seed)
    return Prepared(loaded, scenario, design, regulator, from_baseline, floor)

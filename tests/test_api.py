"""The public Python API (load_experiment, run_experiment, open_run) against `ilccf learn`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

import ilccf_cli
from ilccf_cli.cli import app
from ilccf_cli.experiment import execution_attrs, execution_datasets

from .conftest import CONFIGS

CASE1 = CONFIGS / "experiments" / "case1_fixed_rho025.toml"


@pytest.mark.slow
def test_import_ilccf_cli_leaves_the_api_and_the_numerical_core_unloaded() -> None:
    code = (
        "import sys, ilccf_cli\n"
        "heavy = [m for m in ('ilccf_cli.api', 'ilccf_cli.experiment', 'pinocchio', 'h5py') "
        "if m in sys.modules]\n"
        "print('loaded:', heavy, callable(ilccf_cli.run_experiment))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "loaded: [] True" in out.stdout, out.stdout


def test_the_api_functions_are_documented_with_examples() -> None:
    for name in ("load_experiment", "run_experiment", "open_run"):
        doc = getattr(ilccf_cli, name).__doc__
        assert doc and "Parameters" in doc and "Returns" in doc and "Examples" in doc, name


def test_overrides_as_a_mapping_equal_the_set_texts() -> None:
    a = ilccf_cli.load_experiment(CASE1, {"learning.iterations": 2, "regulator.rho": 0.3})
    b = ilccf_cli.load_experiment(CASE1, ["learning.iterations=2", "regulator.rho=0.3"])
    assert a.config == b.config and a.name == b.name
    assert a.iterations == 2 and a.config.regulator.rho == 0.3


def test_to_dataframe_without_pandas_says_what_it_needs(monkeypatch: pytest.MonkeyPatch) -> None:
    result = ilccf_cli.RunResult("x", "complete", "", [], {"iteration": np.zeros(0)})
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas raises ImportError
    with pytest.raises(ImportError, match="needs pandas"):
        result.to_dataframe()


@pytest.mark.slow
def test_case1_two_iterations_through_the_api_equal_ilccf_learn_bit_for_bit(
    tmp_path: Path,
) -> None:
    """Every stored signal and per-iteration metric of the API's run is that of `ilccf learn`."""
    out = tmp_path / "cli.h5"
    result = CliRunner().invoke(
        app, ["learn", str(CASE1), "-o", str(out), "--set", "learning.iterations=2"]
    )
    assert result.exit_code == 0, result.output
    experiment = ilccf_cli.load_experiment(CASE1, {"learning.iterations": 2})
    run = ilccf_cli.run_experiment(experiment)
    assert run.status == "complete" and len(run.executions) == 3
    with h5py.File(out, "r") as h5:
        assert h5.attrs["name"] == run.name
        stored = h5["executions"]
        assert sorted(stored) == ["0", "1", "2"]
        for e in run.executions:
            group = stored[str(e.index)]
            data = execution_datasets(e)
            assert set(data) <= set(group), set(data) - set(group)
            for name, value in data.items():
                a, b = np.asarray(value), group[name][()]
                assert a.dtype == b.dtype and a.shape == b.shape, name
                assert a.tobytes() == b.tobytes(), f"execution {e.index}: {name} differs"
            for key, value in execution_attrs(e).items():
                if key == "update_time_s":  # a wall-clock time, not a result
                    continue
                assert np.array_equal(np.asarray(group.attrs[key]), np.asarray(value)), key
    for key in (
        "rms_position_mm",
        "max_position_mm",
        "rms_orientation_rad",
        "rms_position_mm_true",
    ):
        stored_values = [e.metrics[key] for e in run.executions]
        assert run.metrics[key].tolist() == stored_values
    opened = ilccf_cli.open_run(out)
    assert [e.index for e in opened.executions] == [0, 1, 2]
    for e, mine in zip(opened.executions, run.executions, strict=True):
        assert e.e_position_mm.tobytes() == mine.e_position_mm.tobytes()
    # and written by the API itself: the same file content
    api_out = tmp_path / "api.h5"
    again = ilccf_cli.run_experiment(experiment, output=api_out)
    assert again.file == api_out and again.metrics["rms_position_mm"].tolist() == (
        run.metrics["rms_position_mm"].tolist()
    )
    with h5py.File(out, "r") as a, h5py.File(api_out, "r") as b:
        for index in ("0", "1", "2"):
            for name in a["executions"][index]:
                x, y = a["executions"][index][name][()], b["executions"][index][name][()]
                if np.asarray(x).dtype == object:
                    assert np.asarray(x).tolist() == np.asarray(y).tolist(), name
                else:
                    assert np.asarray(x).tobytes() == np.asarray(y).tobytes(), name

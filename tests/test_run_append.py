"""Run files that change whole or not at all: a run created before its first execution
(``commit="finish"``) and executions added to a copy of a run (``RunWriter.reopen``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.errors import StorageError
from ilccf_cli.storage import RunWriter, read_run, verify_run

T, M = 10, 6


def _header() -> tuple[dict, dict]:
    attrs = {
        "name": "appended",
        "mode": "step",
        "components": json.dumps(["eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6", "eps_t"]),
        "rule_names": json.dumps([]),
        "config_files": json.dumps({}),
    }
    path_group = {
        "time": np.arange(T + 1) * 1e-3,
        "P": np.zeros((T + 1, 3)),
        "q": np.zeros((T + 1, M)),
        "center_m": np.zeros(3),
        "radius_m": 0.02,
        "normal": np.array([0.0, 0.0, 1.0]),
        "joint_names": json.dumps([f"joint_{i}" for i in range(1, M + 1)]),
    }
    return attrs, path_group


def _execution(j: int) -> tuple[dict, dict]:
    e_pos = np.full(T, 1.0 + j)
    datasets = {
        "time": np.arange(T + 1) * 1e-3,
        "encoder": np.full((T + 1, M), 0.1 * j),
        "y": np.full((T + 1, M), 0.1 * j),
        "e_position": e_pos,
        "e_orientation": np.full(T, 1e-3),
    }
    attrs = {
        "index": j,
        "rms_position_mm": float(np.sqrt(np.mean(e_pos**2))),
        "max_position_mm": float(e_pos.max()),
        "rms_orientation_rad": 1e-3,
        "max_orientation_rad": 1e-3,
    }
    return datasets, attrs


def test_a_run_committed_at_finish_exists_without_executions(tmp_path: Path) -> None:
    file = tmp_path / "run.h5"
    writer = RunWriter(file, *_header(), commit="finish")
    assert not file.exists()  # nothing under the final name before finish
    assert writer.finish("waiting")
    stored = read_run(file)
    assert stored.executions == [] and stored.attrs["status"] == "waiting"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


@pytest.mark.slow
def test_reopen_adds_executions_and_commits_whole(tmp_path: Path) -> None:
    file = tmp_path / "run.h5"
    RunWriter(file, *_header(), commit="finish").finish("waiting")
    for j in range(3):
        writer = RunWriter.reopen(file)
        assert writer.count == j
        writer.add(j, *_execution(j))
        before = file.read_bytes()
        assert file.read_bytes() == before  # unchanged until finish
        writer.finish("waiting")
    verify_run(file)
    stored = read_run(file)
    assert [e.index for e in stored.executions] == [0, 1, 2]
    assert np.array_equal(stored.executions[2].signal("encoder"), np.full((T + 1, M), 0.2))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_a_reopened_run_that_is_discarded_is_unchanged_byte_for_byte(tmp_path: Path) -> None:
    file = tmp_path / "run.h5"
    RunWriter(file, *_header(), commit="finish").finish("waiting")
    writer = RunWriter.reopen(file)
    writer.add(0, *_execution(0))
    writer.finish("waiting")
    before = file.read_bytes()
    writer = RunWriter.reopen(file)
    writer.add(1, *_execution(1))
    writer.discard()
    assert file.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_reopen_of_a_missing_run_is_a_storage_error(tmp_path: Path) -> None:
    with pytest.raises(StorageError, match="cannot add to the run file"):
        RunWriter.reopen(tmp_path / "absent.h5")

"""One table per execution of a run file, with named columns and units, for CSV, MAT and Parquet.

A table has one row per sample k = 0..T. Every signal of the execution becomes one column per
joint, error component or rule, named ``<signal>_<joint>`` (``r_joint_1``), by the component
(``eps_p1``, ``theta_p1``) or ``firing_<rule>``; scalar signals keep their names
(``e_position``). A signal that is not defined at a sample (the command r at k = T, the error
eps at k = 0) holds NaN there. Booleans become 0/1. Every column has a unit.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

import h5py
import numpy as np
from numpy.typing import NDArray

from ilccf_cli.storage._hdf5 import COLUMN_AXES, DATASETS

FloatArray = NDArray[np.float64]

#: Where each sample range starts in the table's rows k = 0..T.
_FIRST_ROW = {"k = 0..T": 0, "k = 0..T-1": 0, "k = 1..T": 1}
#: Units of the eps components, in order (the tangential one last).
_EPS_UNITS = {
    "eps_p1": "m^2",
    "eps_p2": "m",
    "eps_o1": "1",
    "eps_o2": "1",
    "eps_q6": "rad",
    "eps_n": "m",
    "eps_b": "m",
    "eps_t": "m",
}


@dataclass(frozen=True)
class Table:
    """One execution as columns of equal length T + 1.

    Attributes
    ----------
    index : execution number j.
    columns : column name -> (T + 1,) values, in order.
    units : column name -> unit.
    """

    index: int
    columns: dict[str, FloatArray]
    units: dict[str, str]


def identifier(text: str) -> str:
    """A name usable as a MATLAB field and a Parquet column: letters, digits and ``_``."""
    out = re.sub(r"[^A-Za-z0-9_]+", "_", text).strip("_")
    return out if out and out[0].isalpha() else f"x_{out}"


def _column_names(name: str, axis: str | None, labels: dict[str, list[str]], n: int) -> list[str]:
    if axis == "joint":
        return [identifier(f"{name}_{joint}") for joint in labels["joint"]]
    if axis == "component":
        if name == "eps":
            return [identifier(c) for c in labels["component"]]
        return [identifier(f"{name}_{c.removeprefix('eps_')}") for c in labels["component"]]
    if axis == "rule":
        return [identifier(f"{name}_{rule}") for rule in labels["rule"]]
    return [identifier(f"{name}_{i}") for i in range(n)]


def execution_table(group: h5py.Group, labels: dict[str, list[str]]) -> Table:
    """The table of one stored execution group.

    Parameters
    ----------
    group : h5py.Group
        ``/executions/<j>`` of a run file.
    labels : dict
        ``joint``, ``component`` and ``rule`` names (the run's axes).
    """
    rows = len(group["time"])
    columns: dict[str, FloatArray] = {"k": np.arange(rows, dtype=float)}
    units = {"k": "1"}
    for name, (unit, samples) in DATASETS.items():
        if name not in group:
            continue
        data = np.asarray(group[name][()], dtype=float)
        first = _FIRST_ROW[samples]
        block = data.reshape(len(data), -1)
        axis = COLUMN_AXES.get(name) if data.ndim == 2 else None
        names = [name] if data.ndim == 1 else _column_names(name, axis, labels, block.shape[1])
        for i, column in enumerate(names):
            values = np.full(rows, np.nan)
            values[first : first + len(block)] = block[:, i]
            columns[column] = values
            if name == "eps" and axis == "component":
                component = labels["component"][i]
                held = "rad" if component.startswith("eps_q") else ""  # every held joint
                units[column] = _EPS_UNITS.get(component, held)
            else:
                units[column] = unit
    return Table(int(group.attrs.get("index", -1)), columns, units)


def run_tables(file: h5py.File) -> list[Table]:
    """Every execution of an open run file as a table, in order of the index."""
    path = file["path"]
    labels = {
        "joint": list(json.loads(path.attrs["joint_names"])),
        "component": list(json.loads(file.attrs["components"])),
        "rule": list(json.loads(file.attrs.get("rule_names", "[]"))),
    }
    executions = file["executions"]
    return [
        execution_table(executions[name], labels)
        for name in sorted((n for n in executions if n.isdigit()), key=int)
    ]

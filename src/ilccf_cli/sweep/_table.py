"""The tidy results table of a sweep: one row per point, written as Parquet beside a CSV.

A row holds the point's parameters (one column per axis, named by its KEY), ``point``, ``name``,
``config_hash`` (of the effective config), ``status`` (complete | diverged | failed) and
``message``, and every metric of ``ilccf report --json`` of the point's run, flattened:

- ``{baseline,best,last}_{rms,max}_{position_mm,orientation_rad}`` and their ``_true`` twins;
  ``best_iteration``, ``best_orientation_iteration``, ``last_iteration``, ``executions``;
- ``position_reduction``, ``orientation_reduction`` (baseline RMS / best RMS);
- ``measurement_floor_mm`` (the run's root attribute) and ``iterations_to_2x_floor``: the first
  learning iteration whose measured RMS position error is at most twice the floor (None when
  none is, or the floor is zero);
- local divergence by M1 (true error) and M2 (measured envelope), SPEC §8, for ``X`` = ``m1``,
  ``m2``: ``local_divergence_X_last`` and ``local_divergence_X_last_share`` (samples flagged at
  the last execution kept, and their share of T), ``local_divergence_X_max`` and
  ``local_divergence_X_max_execution`` (the most in one execution), ``local_divergence_X_first``
  (the first learning iteration with more than 2 % of T flagged); M1 is empty without the true
  error; ``fallback_total``;
- ``admissible``, ``inadmissible_executions`` (how many), and the sums over the executions of
  ``saturated_samples``, ``velocity_samples``, ``command_outside_samples``;
- per execution, as lists: ``rms_position_mm_per_execution`` and the other seven metrics,
  ``admissible_per_execution``, ``local_divergence_m1_per_execution`` and ``_m2_``;
- ``wall_time_s`` (load, prepare, run and summary of the point on its worker), ``cpu_time_s``
  (the worker process's CPU time over the same span: below the wall time when the worker waited
  for a core), ``worker``, ``finished_utc``; ``batch_points``, the points of the batch the point
  ran in (1: alone), whose wall and CPU time the batch's points share equally.

Both files are written to temporary names (with the writer's pid) and renamed over the old ones
only when both are whole, so a killed sweep or a full disk never leaves a half-written table or a
Parquet file beside a CSV of another state. The CSV writes lists as JSON. ``run_file`` names a
point's kept run file (``--keep-runs``), relative to the folder.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ilccf_cli.errors import InputError, StorageError
from ilccf_cli.report import DIVERGENCE, METRIC_KEYS, ExecutionMetrics, RunSummary
from ilccf_cli.storage import json_depth, temporary_name

PARQUET = "results.parquet"
CSV = "results.csv"
META = "sweep.json"
#: Largest sweep.json read, bytes, and its deepest nesting.
_MAX_META = 16 << 20
_MAX_DEPTH = 16
_KINDS = ("grid", "zip", "monte-carlo")

#: statuses of rows that are results (a resumed sweep skips them); "failed" rows are run again.
FINAL = ("complete", "diverged")
#: columns that differ between two runs of the same point (not results).
RUN_COLUMNS = ("wall_time_s", "cpu_time_s", "worker", "finished_utc", "batch_points")


def _metrics(prefix: str, m: ExecutionMetrics | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    d = m.as_dict() if m is not None else {}
    for key in METRIC_KEYS:
        out[f"{prefix}_{key}"] = d.get(key)
        out[f"{prefix}_{key}_true"] = d.get(f"{key}_true")
    return out


def _sum(executions: Sequence[ExecutionMetrics], key: str) -> int | None:
    values = [e.checks[key] for e in executions if e.checks is not None and key in e.checks]
    return int(sum(int(v) for v in values)) if values else None


def metrics_row(summary: RunSummary, floor_mm: float) -> dict[str, Any]:
    """The metric columns of a row, from the summary of the point's run and its floor (mm)."""
    executions = summary.executions
    last = executions[-1] if executions else None
    dicts = [e.as_dict() for e in executions]
    row: dict[str, Any] = {"executions": len(executions)}
    row |= _metrics("baseline", summary.baseline)
    row |= _metrics("best", summary.best)
    row |= _metrics("last", last)
    row["best_iteration"] = None if summary.best is None else summary.best.index
    orientation = summary.best_orientation
    row["best_orientation_iteration"] = None if orientation is None else orientation.index
    row["last_iteration"] = None if last is None else last.index
    row["position_reduction"] = summary.position_reduction
    row["orientation_reduction"] = summary.orientation_reduction
    row["measurement_floor_mm"] = floor_mm
    reached = [
        d["index"]
        for d in dicts
        if d["index"] >= 1
        and floor_mm > 0.0
        and d["rms_position_mm"] is not None
        and d["rms_position_mm"] <= 2.0 * floor_mm
    ]
    row["iterations_to_2x_floor"] = reached[0] if reached else None
    for which, block in summary.divergence_document().items():
        row[f"local_divergence_{which}_last"] = block["last"]
        row[f"local_divergence_{which}_last_share"] = block["last_share"]
        row[f"local_divergence_{which}_max"] = block["max"]
        row[f"local_divergence_{which}_max_execution"] = block["max_execution"]
        row[f"local_divergence_{which}_first"] = block["first_above_limit"]
    row["fallback_total"] = summary.fallback_total
    inadmissible = summary.inadmissible
    row["admissible"] = None if inadmissible is None else not inadmissible
    row["inadmissible_executions"] = None if inadmissible is None else len(inadmissible)
    for key in ("saturated_samples", "velocity_samples", "command_outside_samples"):
        row[key] = _sum(executions, key)
    for key in METRIC_KEYS:
        row[f"{key}_per_execution"] = [d[key] for d in dicts]
        row[f"{key}_true_per_execution"] = [d[f"{key}_true"] for d in dicts]
    row["admissible_per_execution"] = [e.admissible for e in executions]
    for which in DIVERGENCE:
        row[f"local_divergence_{which}_per_execution"] = [e.divergence(which) for e in executions]
    return row


def _cell(value: Any) -> Any:
    if isinstance(value, list | dict):
        return json.dumps(value)
    return "" if value is None else value


def _write_synced(tmp: Path, write: Any) -> None:
    write(tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())


def _columns(rows: Sequence[dict[str, Any]], first: Sequence[str]) -> list[str]:
    columns = list(first)
    for row in rows:
        columns += [key for key in row if key not in columns]
    return columns


def write_table(folder: Path, rows: Sequence[dict[str, Any]], first: Sequence[str]) -> None:
    """Write ``rows`` (sorted by ``point``) to ``folder``/results.parquet and results.csv.

    ``first`` are the leading columns (point, parameters, …); every other key follows in the
    order first seen. Each file is replaced atomically.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["point"])
    columns = _columns(rows, first)
    table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])

    def write_csv(tmp: Path) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            for r in rows:
                writer.writerow([_cell(r.get(c)) for c in columns])

    # Both files are written in full before either replaces its old version: a full disk leaves
    # the last table whole (both files), never a new Parquet beside an old or missing CSV.
    parquet_tmp = folder / temporary_name(PARQUET, "tmp")
    csv_tmp = folder / temporary_name(CSV, "tmp")
    try:
        _write_synced(parquet_tmp, lambda tmp: pq.write_table(table, tmp))
        _write_synced(csv_tmp, write_csv)
        os.replace(parquet_tmp, folder / PARQUET)
        os.replace(csv_tmp, folder / CSV)
    except OSError as exc:
        reason = exc.strerror or " ".join(str(exc).split())[:160]
        raise StorageError(
            f"{folder}: cannot write the sweep table ({reason}); the table as last written is "
            "kept (rerun the same command to resume)"
        ) from None
    finally:
        parquet_tmp.unlink(missing_ok=True)
        csv_tmp.unlink(missing_ok=True)


def read_table(folder: Path) -> list[dict[str, Any]]:
    """The rows of ``folder``/results.parquet, or [] when there is none yet."""
    import pyarrow.parquet as pq

    file = folder / PARQUET
    if not file.exists():
        return []
    try:
        return list(pq.read_table(file).to_pylist())
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise InputError(f"{file}: cannot read the sweep table: {exc}") from None


def read_meta(folder: Path, rows: Sequence[dict[str, Any]] | None = None) -> dict[str, Any]:
    """``folder``/sweep.json, checked: an object naming the sweep, its kind and its axes.

    With ``rows`` (the table), every axis must be a column of it and every row have a point
    number. InputError naming the file and field otherwise.
    """
    file = folder / META
    try:
        if file.stat().st_size > _MAX_META:
            raise InputError(f"{file}: expected at most {_MAX_META >> 20} MB, found more")
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{file}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{file}: not UTF-8 text") from None
    if json_depth(text) > _MAX_DEPTH:
        raise InputError(f"{file}: expected JSON nested at most {_MAX_DEPTH} deep")
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{file}: not JSON ({' '.join(str(exc).split())[:120]})") from None
    if not isinstance(meta, dict):
        raise InputError(f"{file}: expected a JSON object, found {type(meta).__name__}")
    axes = meta.get("axes", [])
    if not isinstance(axes, list) or not all(isinstance(a, str) for a in axes):
        raise InputError(f"{file}: field 'axes': expected a list of keys, found {axes!r:.80}")
    if not isinstance(meta.get("name", ""), str):
        raise InputError(f"{file}: field 'name': expected a text, found {meta['name']!r:.80}")
    if meta.get("kind", "grid") not in _KINDS:
        raise InputError(
            f"{file}: field 'kind': expected one of {', '.join(_KINDS)}, found "
            f"{meta.get('kind')!r:.80}"
        )
    for row in rows or ():
        point = row.get("point")
        if not isinstance(point, int) or isinstance(point, bool):
            raise InputError(
                f"{folder / PARQUET}: column 'point': expected a point number, found {point!r}"
            )
    if rows:
        missing = [axis for axis in axes if axis not in rows[0]]
        if missing:
            raise InputError(
                f"{file}: field 'axes': names {missing[0]!r}, which is not a column of "
                f"{folder / PARQUET} (the files are of two sweeps?)"
            )
    return meta

"""HDF5 run files: one group per execution, written and flushed as each execution completes.

Layout (also in the README)::

    /                       attrs: format, version, created, seed, name, design, regulator,
                                   status (running | complete | diverged | interrupted | failed),
                                   message,
                                   config_files (JSON {path: TOML/URDF text})
    /path                   datasets time (T+1,) s, P (T+1, 3) m, tangent (T+1, 3), q (T+1, m)
                            rad, center_m (3,) m, normal (3,), tool_axis (3,), each with `unit`;
                            attrs: radius_m, q6_rad, joint_names; a path of segments adds
                            kind = "segments", frame_normal and frame_binormal (T+1, 3) and has
                            radius_m = 0; an arm with locked or several held joints adds
                            held_joints, locked_joints (JSON) and held_rad (h,) rad; a tool
                            axis interpolated between keys adds axis (T+1, 3)
    /limits                 datasets lower, upper (m,) rad, velocity (m,) rad/s, effort (m,) N m
    /executions/<j>         j = 0 is the baseline; datasets below; attrs: index, kind, metrics,
                            diverged, fallback_count
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from ilccf_cli import __version__
from ilccf_cli._signals import INTERRUPTS
from ilccf_cli.errors import InputError, StorageError
from ilccf_cli.storage._claim import writer_of
from ilccf_cli.storage._files import check_name_length, remove_stale

FORMAT = "ilccf-run-1"
#: Room kept free beyond an execution's data (metadata, the final status), bytes. HDF5 does not
#: recover from a write that fails for want of space (h5py then crashed in 2 of 5 tries), so an
#: execution is written only if it fits with this margin.
SPACE_MARGIN = 1 << 20
#: Objects of a file whose write failed: never deallocated (deallocating them crashes h5py).
_FAILED: list[Any] = []

#: name -> (unit, samples) of every per-execution dataset.
DATASETS: dict[str, tuple[str, str]] = {
    "time": ("s", "k = 0..T"),
    "r": ("rad", "k = 0..T-1"),
    "y": ("rad", "k = 0..T"),
    "encoder": ("rad", "k = 0..T"),
    "q": ("rad", "k = 0..T"),
    "qdot": ("rad/s", "k = 0..T"),
    "tau": ("N m", "k = 0..T-1"),
    "tau_demand": ("N m", "k = 0..T-1"),
    "eps": ("m^2, m, 1, 1, rad[, m]", "k = 1..T"),
    "theta": ("1", "k = 1..T"),
    "e_position": ("mm", "k = 1..T"),
    "e_orientation": ("rad", "k = 1..T"),
    "e_position_true": ("mm", "k = 1..T"),
    "e_orientation_true": ("rad", "k = 1..T"),
    "local_divergence_m1": ("bool", "k = 1..T"),
    "local_divergence_m2": ("bool", "k = 1..T"),
    "r_next": ("rad", "k = 0..T-1"),
    "firing": ("1", "k = 1..T"),
    "fallback": ("bool", "k = 1..T"),
}
#: name -> unit of the /path and /limits datasets.
PATH_UNITS: dict[str, str] = {
    "time": "s",
    "P": "m",
    "tangent": "1",
    "q": "rad",
    "center_m": "m",
    "normal": "1",
    "tool_axis": "1",
    "frame_normal": "1",
    "frame_binormal": "1",
    "held_rad": "rad",
    "axis": "1",
}
LIMIT_UNITS: dict[str, str] = {"lower": "rad", "upper": "rad", "velocity": "rad/s", "effort": "N m"}
#: Second axis of the (samples, columns) datasets: the name of its dimension scale.
COLUMN_AXES: dict[str, str] = {
    "r": "joint",
    "y": "joint",
    "encoder": "joint",
    "q": "joint",
    "qdot": "joint",
    "tau": "joint",
    "tau_demand": "joint",
    "r_next": "joint",
    "eps": "component",
    "theta": "component",
    "firing": "rule",
}
#: Sample range of a dataset (its ``samples`` attribute) -> the time axis it lies on.
TIME_AXES = {"k = 0..T": "time", "k = 0..T-1": "time_command", "k = 1..T": "time_error"}
METRICS = ("rms_position_mm", "max_position_mm", "rms_orientation_rad", "max_orientation_rad")


def check_writable(file: Path) -> None:
    """Raise InputError unless a regular file can be written at ``file``; nothing is created.

    ``file`` must be a new name or an existing regular file (a device, FIFO or folder is refused),
    and its nearest existing folder must let a file be created in it (tried, not assumed: root
    passes permission checks on /proc too).
    """
    try:
        file.resolve(strict=False)
    except (RuntimeError, OSError):  # RuntimeError: Python 3.11's report of a symlink loop
        raise InputError(f"{file}: is a symbolic link loop") from None
    too_long = check_name_length(file)
    if too_long is not None:
        raise InputError(f"{file}: name too long: {too_long}; choose a shorter name")
    if file.is_dir():
        raise InputError(f"{file}: expected a file name, found a directory")
    if file.exists() and not file.is_file():
        raise InputError(f"{file}: exists and is not a regular file")
    folder = file.parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{file}: {folder} is not a folder")
    probe = folder / f".ilccf-probe-{os.getpid()}"
    try:
        os.close(os.open(probe, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{file}: cannot write in {folder} ({exc.strerror})") from None


class RunWriter:
    """Create a run file and add executions to it.

    The run is written to a hidden temporary file beside ``file``, which replaces ``file`` when the
    first execution has been written: an existing run of the same name survives a run that fails
    before that, and no empty file is left. Each :meth:`add` writes one execution group and
    flushes, so a run that stops early leaves every completed execution readable. :meth:`finish`
    records the final status (or removes the file if no execution was written).

    With ``commit="finish"`` the temporary file replaces ``file`` only in :meth:`finish`, also
    with no execution (``ilccf step`` creates a run before its first execution), and a failed
    write leaves ``file`` as it was. :meth:`reopen` adds executions to a copy of an existing run
    in that way: the run file changes whole or not at all.
    """

    def __init__(
        self,
        file: Path,
        attrs: dict[str, Any],
        path_group: dict[str, Any],
        limits: dict[str, NDArray[Any]] | None = None,
        labels: dict[str, list[str]] | None = None,
        commit: str = "first",
    ) -> None:
        self._labels = labels or {}
        self._at_finish = commit == "finish"
        check_writable(file)
        if file.is_symlink():
            file = file.resolve()  # write the run where the link points, keep the link
        self.file = file
        self.count = 0
        self._busy = False  # inside an HDF5 call: a signal handler must not touch the file
        self._closed = False
        self._tmp = file.with_name(f".{file.name}.{os.getpid()}.part")
        self._renamed = False  # the temporary file took the final name (first execution done)
        remove_stale(file.parent, only=file.name)  # .part files of writers that were killed
        header = sum(np.asarray(v).nbytes for v in path_group.values() if hasattr(v, "nbytes"))
        header += sum(len(str(v)) for v in attrs.values())
        try:
            file.parent.mkdir(parents=True, exist_ok=True)
            self._check_space(header)  # HDF5 must not run out of room (see SPACE_MARGIN)
        except OSError as exc:
            raise StorageError(
                f"{file}: cannot write the run file ({_reason(exc)}); no file written"
            ) from None
        INTERRUPTS.add_cleanup(self._drop_tmp)  # a stop at once before the rename: no .part
        try:
            self._h5 = h5py.File(self._tmp, "w")
        except OSError as exc:
            self._remove_tmp()
            raise InputError(
                f"{file}: cannot create the run file ({exc.strerror or exc})"
            ) from None
        try:
            self._busy = True
            self._write_header(attrs, path_group, limits or {})
        except OSError as exc:  # inside HDF5: do not close a file it failed to write
            _FAILED.append(self._h5)
            self._closed = True
            self._remove_tmp()
            raise StorageError(
                f"{file}: cannot write the run file ({_reason(exc)}); no file written"
            ) from None
        except BaseException:
            self.discard()
            raise
        finally:
            self._busy = False

    def _write_header(
        self, attrs: dict[str, Any], path_group: dict[str, Any], limits: dict[str, NDArray[Any]]
    ) -> None:
        for key, value in attrs.items():
            self._h5.attrs[key] = value
        self._h5.attrs["format"] = FORMAT
        self._h5.attrs["version"] = __version__
        self._h5.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
        self._h5.attrs["status"] = "running"
        group = self._h5.create_group("path")
        for key, value in path_group.items():
            if isinstance(value, np.ndarray) and value.ndim >= 1 and value.dtype != object:
                ds = _dataset(group, key, value)
                ds.attrs["unit"] = PATH_UNITS.get(key, "")
            else:
                group.attrs[key] = value
        self._header_scales(group)
        if limits:
            group = self._h5.create_group("limits")
            for key, value in limits.items():
                ds = _dataset(group, key, np.asarray(value, dtype=float))
                ds.attrs["unit"] = LIMIT_UNITS[key]
            self._header_scales(group)
        self._h5.create_group("executions")
        self._h5.flush()

    def add(self, index: int, datasets: dict[str, NDArray[Any]], attrs: dict[str, Any]) -> None:
        """Write execution ``index`` with its datasets and attributes, then flush.

        The group is written as ``executions/_writing`` and renamed when complete, so an
        interruption in the middle leaves no execution without its metrics. If the write fails
        (disk full, I/O error), the file keeps the completed executions with status ``failed``
        (or is removed if there are none) and :class:`~ilccf_cli.errors.StorageError` is raised.
        The signals' axes get HDF5 dimension scales (:meth:`_scales`).
        """
        self._busy = True
        try:
            self._add(index, datasets, attrs)
        except OSError as exc:
            # Refused before writing (no room): the file is whole and can be marked; failed inside
            # HDF5: the library's state is not to be trusted, the file keeps its last flush.
            refused = getattr(exc, "filename", None) == "(not written)"
            kept = self._salvage(f"cannot write execution {index}: {_reason(exc)}", refused)
            raise StorageError(
                f"{self.file}: cannot write execution {index} ({_reason(exc)}); {kept}"
            ) from None
        finally:
            self._busy = False

    def _add(self, index: int, datasets: dict[str, NDArray[Any]], attrs: dict[str, Any]) -> None:
        self._check_space(sum(np.asarray(data).nbytes for data in datasets.values()))
        executions = self._h5["executions"]
        if "_writing" in executions:
            del executions["_writing"]
        group = executions.create_group("_writing")
        self._objects = [executions, group]
        for name, data in datasets.items():
            ds = _dataset(group, name, data)
            self._objects.append(ds)
            unit, samples = DATASETS[name]
            ds.attrs["unit"] = unit
            ds.attrs["samples"] = samples
        self._scales(group)
        for key, value in attrs.items():
            group.attrs[key] = value
        executions.move("_writing", str(index))
        self._h5.flush()
        if self.count == 0 and not self._at_finish:
            os.replace(self._tmp, self.file)  # the open file goes on under its final name
            self._renamed = True
            INTERRUPTS.drop_cleanup(self._drop_tmp)
        self.count += 1

    def _scales(self, group: h5py.Group) -> None:
        """Attach dimension scales to every signal of an execution group.

        Time axes: ``time`` (k = 0..T, the ``time`` dataset itself), ``time_command`` (k =
        0..T-1) and ``time_error`` (k = 1..T), in s; column axes: ``joint``, ``component`` and
        ``rule`` with the names as values (the ``labels`` given to the writer). xarray (h5netcdf)
        and HDFView then label the axes by name.
        """
        time = group["time"][()]
        scales: dict[str, h5py.Dataset] = {}
        for name, values in (
            ("time", None),
            ("time_command", time[:-1]),
            ("time_error", time[1:]),
            *((axis, labels) for axis, labels in self._labels.items()),
        ):
            if values is None:
                ds = group["time"]
            elif isinstance(values, list):  # names: variable-length strings take no checksum
                ds = group.create_dataset(name, data=np.array(values, dtype=h5py.string_dtype()))
            else:
                ds = _dataset(group, name, values)
                ds.attrs["unit"] = "s"
            ds.make_scale(name)
            scales[name] = ds
        for name in DATASETS:
            if name == "time" or name not in group:
                continue
            ds = group[name]
            ds.dims[0].attach_scale(scales[TIME_AXES[DATASETS[name][1]]])
            axis = COLUMN_AXES.get(name)
            if ds.ndim == 2 and axis in scales and ds.shape[1] == len(scales[axis]):
                ds.dims[1].attach_scale(scales[axis])

    def _header_scales(self, group: h5py.Group) -> None:
        """Dimension scales of ``/path`` and ``/limits``: ``time``, ``xyz`` and ``joint``.

        Each axis of a dataset is labelled by its length: T + 1 samples (the group's ``time``
        dataset), 3 (``xyz``: x, y, z), or the number of joints (``joint``: their names, when
        the writer was given them). xarray (h5netcdf) then opens the groups with named
        dimensions instead of ``phony_dim_*``.
        """
        datasets = [name for name in group if isinstance(group[name], h5py.Dataset)]
        scales: dict[int, h5py.Dataset] = {}
        if "time" in group:
            group["time"].make_scale("time")
            scales[len(group["time"])] = group["time"]
        joints = self._labels.get("joint", [])
        sizes = {size for name in datasets for size in group[name].shape}
        for name, labels in (("xyz", ["x", "y", "z"]), ("joint", joints)):
            if labels and len(labels) in sizes and len(labels) not in scales:
                ds = group.create_dataset(name, data=np.array(labels, dtype=h5py.string_dtype()))
                ds.make_scale(name)
                scales[len(labels)] = ds
        for name in datasets:
            ds = group[name]
            if name == "time":
                continue
            for axis, size in enumerate(ds.shape):
                if size in scales:
                    ds.dims[axis].attach_scale(scales[size])

    def _check_space(self, nbytes: int) -> None:
        """Raise OSError(ENOSPC) unless ``nbytes`` of data fit on the file's disk with a margin."""
        try:
            stat = os.statvfs(self._tmp.parent)
        except OSError:
            return
        free = stat.f_bavail * stat.f_frsize
        need = int(nbytes * 1.1) + SPACE_MARGIN
        if free < need:
            raise OSError(
                errno.ENOSPC,
                f"No space left on device: about {need / 1e6:.1f} MB needed, "
                f"{free / 1e6:.1f} MB free",
                "(not written)",
            )

    def _salvage(self, message: str, whole: bool) -> str:
        """After a failed write: mark the file failed and close it if ``whole``, else leave it.

        A write that failed inside HDF5 leaves the library in a state where more writes (or
        closing) crash it, so nothing more is written. The file is then what the failed write
        left: in tries on a full tmpfs, HDF5 had already updated the group of the executions in
        place and the file was damaged. That is why :meth:`_check_space` refuses a write that
        would not fit before it starts; this path remains for a disk filled by another process.
        """
        _FAILED.extend(getattr(self, "_objects", []))  # see _FAILED
        self._objects = []
        if self._at_finish:  # nothing was committed: the run file is as it was
            if whole:
                self.discard()
            else:
                _FAILED.append(self._h5)
                self._closed = True
                self._remove_tmp()
            return f"{self.file} is unchanged"
        if self.count == 0:
            if whole:
                self.discard()
            else:
                _FAILED.append(self._h5)
                self._closed = True
                self._remove_tmp()
            return "no execution completed, no file written"
        if not whole:
            _FAILED.append(self._h5)
            self._closed = True
            return (
                f"{self.file} was left as last flushed, with {self.count} completed "
                "execution(s); HDF5 may have damaged it in the failed write "
                "(ilccf report checks it)"
            )
        try:
            executions = self._h5["executions"]
            if "_writing" in executions:
                del executions["_writing"]
            self._h5.attrs["status"] = "failed"
            self._h5.attrs["message"] = message
            self._h5.flush()
        except Exception:  # noqa: BLE001, S110 - the disk may refuse even this; the last flush holds
            pass
        self._close()
        return f"kept {self.count} completed execution(s) in {self.file}, status 'failed'"

    def _close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._h5.close()
        except Exception:  # noqa: BLE001, S110 - what was flushed stays readable
            pass

    def abandon(self) -> str:
        """Stop writing at once (called from a signal handler); return what the file keeps.

        Outside an HDF5 call the file is closed with status ``interrupted``; inside one it is
        left as a kill would leave it (readable, every completed execution intact, status
        ``running``); before the first execution the temporary file is removed.
        """
        if not self._renamed:  # no execution complete (or being discarded): leave nothing
            self._closed = True
            self._remove_tmp()
            return "no execution completed, no file written"
        kept = max(self.count, 1)  # renamed after the first execution's flush: it is complete
        if self._closed:
            return f"{self.file} as written"
        if self._busy:
            self._closed = True
            return f"kept {kept} completed execution(s) in {self.file} (status 'running')"
        try:
            self._h5.attrs["status"] = "interrupted"
            self._h5.attrs["message"] = "interrupted twice: stopped at once"
        except Exception:  # noqa: BLE001, S110
            pass
        self._close()
        return f"kept {kept} completed execution(s) in {self.file}"

    def set_root(self, key: str, value: Any) -> None:
        """Set a root attribute (for values known only once the run has started)."""
        self._h5.attrs[key] = value

    def finish(self, status: str, message: str = "") -> bool:
        """Record the run's final status and close the file; return whether a file was kept.

        A run without any completed execution leaves no file (and an earlier run of the same name
        stays as it was).
        """
        if self._closed:
            return self.count > 0 or self._renamed
        if not self.count and not self._at_finish:
            self.discard()
            return False
        self._busy = True
        try:
            executions = self._h5["executions"]
            if "_writing" in executions:
                del executions["_writing"]
            self._h5.attrs["status"] = status
            self._h5.attrs["message"] = message
            self._h5.flush()
        except OSError as exc:
            self._close()
            raise StorageError(
                f"{self.file}: cannot record the run's status '{status}' ({_reason(exc)}); "
                f"its {self.count} completed execution(s) are kept"
            ) from None
        finally:
            self._busy = False
        self._close()
        if self._at_finish:
            try:
                os.replace(self._tmp, self.file)
            except OSError as exc:
                self._remove_tmp()
                raise StorageError(
                    f"{self.file}: cannot replace the run file ({_reason(exc)}); it is unchanged"
                ) from None
            self._renamed = True
            INTERRUPTS.drop_cleanup(self._drop_tmp)
        return True

    @classmethod
    def reopen(cls, file: Path, labels: dict[str, list[str]] | None = None) -> RunWriter:
        """A writer that adds executions to a copy of the run ``file``; :meth:`finish` commits.

        The copy is written beside ``file``; until :meth:`finish` replaces ``file`` with it,
        ``file`` is untouched (a failure or a signal leaves it as it was, byte for byte).
        """
        self = cls.__new__(cls)
        self._labels = labels or {}
        self._at_finish = True
        self.file = file.resolve() if file.is_symlink() else file
        self._busy = False
        self._closed = False
        self._renamed = False
        self._tmp = self.file.with_name(f".{self.file.name}.{os.getpid()}.part")
        INTERRUPTS.add_cleanup(self._drop_tmp)  # a stop at once leaves the run as it was
        try:
            shutil.copyfile(self.file, self._tmp)
            self._check_space(self._tmp.stat().st_size)
            self._h5 = h5py.File(self._tmp, "r+")
        except OSError as exc:
            self._closed = True
            self._remove_tmp()
            raise StorageError(
                f"{file}: cannot add to the run file ({_reason(exc)}); it is unchanged"
            ) from None
        self.count = sum(1 for name in self._h5["executions"] if name.isdigit())
        return self

    def discard(self) -> None:
        """Close and delete the temporary file (nothing was written)."""
        self._close()
        self._remove_tmp()

    def _drop_tmp(self) -> None:
        """On a stop at once: delete the temporary file while it has not become the run file."""
        if not self._renamed:
            self._tmp.unlink(missing_ok=True)

    def _remove_tmp(self) -> None:
        self._tmp.unlink(missing_ok=True)
        INTERRUPTS.drop_cleanup(self._drop_tmp)


def _dataset(group: h5py.Group, name: str, data: Any) -> h5py.Dataset:
    """A dataset with a Fletcher32 checksum (so that flipped bytes are detected on reading)."""
    array = np.asarray(data)
    if array.ndim == 0 or array.size == 0:
        return group.create_dataset(name, data=array)  # a checksum needs chunks, and chunks data
    return group.create_dataset(name, data=array, fletcher32=True)


def _reason(exc: OSError) -> str:
    """The cause of an OSError in a few words (h5py puts the C library's message in the text)."""
    text = str(exc.strerror or exc)
    if text.startswith("No space left on device:"):  # our own check, with the sizes
        return text
    if exc.errno == errno.ENOSPC or "No space left" in text or "errno = 28" in text:
        return "No space left on device"
    return " ".join(text.split("(")[0].split())[:200] or "I/O error"


@dataclass(frozen=True)
class StoredExecution:
    """Metrics and attributes of one stored execution; signals are read on demand."""

    index: int
    attrs: dict[str, Any]
    file: Path

    def signal(self, name: str) -> NDArray[Any]:
        """Read dataset ``name`` of this execution."""
        with h5py.File(self.file, "r") as h5:
            group = h5["executions"][str(self.index)]
            if name not in group:
                raise InputError(f"{self.file}: execution {self.index} has no dataset '{name}'")
            return np.asarray(group[name][()])


@dataclass(frozen=True)
class StoredRun:
    """A run file: root attributes and its executions in order."""

    file: Path
    attrs: dict[str, Any]
    executions: list[StoredExecution]
    #: What :func:`check_run` verified (sizes and axis names); None from :func:`read_run` alone.
    layout: Any = None

    @property
    def name(self) -> str:
        """The experiment name."""
        return str(self.attrs.get("name", self.file.stem))

    def config_files(self) -> dict[str, str]:
        """Text of every config file the run was made from."""
        return dict(json.loads(self.attrs["config_files"]))


def read_run(file: Path, locked_by_us: bool = False) -> StoredRun:
    """Open a run file and read its attributes; a file that is not a run is an InputError.

    A run that an ilccf process is still writing (it holds the run's lock) is refused as such,
    naming the process, before HDF5 is asked to open it; ``locked_by_us``: the caller holds the
    lock itself (``ilccf step`` reads the run it is about to extend).
    """
    if file.is_dir():
        raise InputError(f"{file}: expected a run file, found a directory")
    if not file.is_file():
        what = "is not a regular file" if file.exists() else "run file not found"
        raise InputError(f"{file}: {what}")
    holder = None if locked_by_us else writer_of(file)
    if holder is not None:
        raise InputError(
            f"{file}: the run is being written by pid {holder}; wait for it to end, then read it"
        )
    try:
        if not h5py.is_hdf5(file):
            raise InputError(f"{file}: not an HDF5 file (an ilccf run file is HDF5)")
        with h5py.File(file, "r") as h5:
            attrs = {k: _plain(v) for k, v in h5.attrs.items()}
            if attrs.get("format") != FORMAT:
                raise InputError(
                    f"{file}: an HDF5 file but not an ilccf run (expected format '{FORMAT}', "
                    f"found {attrs.get('format')!r})"
                )
            if "executions" not in h5 or not isinstance(h5["executions"], h5py.Group):
                raise InputError(f"{file}: run has no 'executions' group (truncated?)")
            groups = h5["executions"]
            names = [name for name in groups if name != "_writing"]  # an interrupted write
            odd = [name for name in names if not name.isdigit() or str(int(name)) != name]
            if odd:
                raise InputError(
                    f"{file}: group 'executions': executions must be named 0, 1, …; found "
                    f"{odd[0]!r}"
                )
            indices = sorted(int(name) for name in names)
            executions = []
            for i in indices:
                g = groups[str(i)]
                missing = [m for m in METRICS if m not in g.attrs]
                if missing:
                    raise InputError(f"{file}: execution {i} lacks metrics {missing} (truncated?)")
                executions.append(
                    StoredExecution(i, {k: _plain(v) for k, v in g.attrs.items()}, file)
                )
    except InputError:  # an HDF5 file that is not a run: said above (InputError is a ValueError)
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        first = " ".join(str(exc).split()).split(" (")[0][:160] or type(exc).__name__
        raise InputError(f"{file}: not a readable HDF5 file ({first})") from None
    return StoredRun(file, attrs, executions)


def check_run(file: Path) -> StoredRun:
    """Read a run file and verify every object of it (the check ``report`` and ``export`` share).

    :func:`read_run` (not being written, HDF5, the format, its executions) and then
    :func:`~ilccf_cli.storage._verify.verify_run` (links, names, shapes, checksums, metrics).
    """
    from dataclasses import replace

    from ilccf_cli.storage._verify import verify_run

    stored = read_run(file)
    return replace(stored, layout=verify_run(file))


def _plain(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value

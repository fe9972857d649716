"""Storage: HDF5 run files."""

from ilccf_cli.storage._hdf5 import (
    DATASETS,
    FORMAT,
    LIMIT_UNITS,
    METRICS,
    PATH_UNITS,
    RunWriter,
    StoredExecution,
    StoredRun,
    check_writable,
    read_run,
)

__all__ = [
    "DATASETS",
    "FORMAT",
    "LIMIT_UNITS",
    "METRICS",
    "PATH_UNITS",
    "RunWriter",
    "check_writable",
    "StoredExecution",
    "StoredRun",
    "read_run",
]

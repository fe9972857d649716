"""Domain errors. The CLI turns each into one line and an exit code."""


class IlccfError(Exception):
    """Base class of every error the tool reports to a user as one line."""

    exit_code = 2


class InputError(IlccfError, ValueError):
    """Bad input: a config, URDF, rule table, CSV or run file that is wrong. Exit code 2."""

    exit_code = 2


class DivergenceError(IlccfError, RuntimeError):
    """The simulation or the learning left its safe region. Exit code 3."""

    exit_code = 3


class StorageError(IlccfError, OSError):
    """A run could not be stored (disk full, I/O error); completed executions are kept. Exit 4."""

    exit_code = 4

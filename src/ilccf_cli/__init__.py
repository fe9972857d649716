"""ilccf: online iterative learning contouring control with fuzzy-regulated convergence."""

from functools import cache
from typing import Any


@cache
def _version() -> str:
    """The installed distribution's version (importlib.metadata costs ~25 ms: read on demand)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("ilccf")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0.0.0+unknown"


def __getattr__(name: str) -> Any:
    """``__version__`` on first use (PEP 562), so that importing the package stays cheap."""
    if name == "__version__":
        return _version()
    raise AttributeError(f"module 'ilccf_cli' has no attribute {name!r}")

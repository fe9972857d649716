"""ilccf: online iterative learning contouring control with fuzzy-regulated convergence."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ilccf")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

"""The ``ilccf`` command line: one module per command group, one error handler for all."""

from ilccf_cli.cli._app import app


def _register() -> None:
    # Each command module registers itself on `app` when imported.
    from ilccf_cli.cli import (  # noqa: F401
        _analyze,
        _export,
        _fuzzy,
        _report,
        _run,
        _schema,
        _sweep,
        _timing,
        _validate,
    )


_register()


def main() -> None:
    """Entry point of the console script."""
    app()


__all__ = ["app", "main"]

"""The typer application, the shared error handler and the consoles."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Annotated, ParamSpec, TypeVar

import typer
from rich.console import Console
from rich.text import Text
from threadpoolctl import threadpool_limits

from ilccf_cli.errors import IlccfError

P = ParamSpec("P")
R = TypeVar("R")

app = typer.Typer(
    name="ilccf",
    help="Online iterative learning contouring control with fuzzy-regulated convergence (ILCCf).",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)
_state = {"debug": False}


@app.callback()
def _root(
    debug: Annotated[bool, typer.Option("--debug", help="Show full tracebacks on errors.")] = False,
) -> None:
    """Online ILCCf on a simulated six-axis robot: validate, simulate, learn, report."""
    _state["debug"] = debug


def report_error(message: str, code: int) -> typer.Exit:
    """Print ``error: message`` as one line on standard error and return the Exit to raise."""
    err_console.print(Text("error: ", style="bold red") + Text(message), soft_wrap=True)
    return typer.Exit(code)


def handle_errors(func: Callable[P, R]) -> Callable[P, R]:
    """Run a command with one BLAS thread and turn an IlccfError into one line and its exit code.

    With ``ilccf --debug`` the exception propagates with its traceback.
    """

    @functools.wraps(func)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            # The numerics are thousands of tiny matrix products: BLAS threads only spin, and
            # with another busy process on the machine they slowed a run thirty-fold (measured).
            with threadpool_limits(limits=1, user_api="blas"):
                return func(*args, **kwargs)
        except IlccfError as exc:
            if _state["debug"]:
                raise
            raise report_error(str(exc), exc.exit_code) from None

    return wrapper

"""The ``--set KEY=VALUE`` option shared by every command that loads an experiment."""

from __future__ import annotations

from typing import Annotated

import typer

SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY=VALUE",
        help="Override a config value (repeatable): KEY dotted into the experiment, or robot.… / "
        "path.… into the files it names, e.g. regulator.rho=0.3, learning.n_e=60, "
        "robot.uncertainty.seed=7; VALUE is TOML. The run name gets a suffix.",
        show_default=False,
    ),
]

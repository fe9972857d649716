"""Regulator configs: the TOML models and `load_regulator`, which also reads the rule tables.

A regulator TOML has a ``kind`` key (``"fixed"``, ``"fuzzy-independent"`` or ``"fuzzy-unified"``)
and the keys of that kind's model below; rule-table paths are relative to the TOML file. Example
(ILCCfi of the paper)::

    kind = "fuzzy-independent"

    [universes]   # or: universes = "baseline"
    eps_p1 = 2.5e-5
    eps_p2 = 1.2e-3
    eps_o1 = 5.0e-5
    eps_o2 = 1.2e-3
    eps_q6 = 3.1e-4

    [output]
    rho_min = 0.1
    rho_max = 0.9

    [operators]
    t_norm = "product"
    implication = "product"
    aggregation = "max"        # or "sum"
    defuzzifier = "centroid"

    [tables]
    position = "position.txt"
    orientation = "orientation.txt"
    q6 = "q6.txt"

``universes = "baseline"`` leaves the universes unset until the experiment takes them from the
baseline execution (the maxima of ``|eps_i|``), as the paper chose its own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    field_serializer,
    field_validator,
    model_validator,
)

from ilccf_cli.config._schema import null_as
from ilccf_cli.config._toml import load_toml, locate, read_text, validate
from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy import (
    FixedRegulator,
    IndependentFuzzyRegulator,
    Regulator,
    UnifiedFuzzyRegulator,
    parse_grid_text,
    parse_unified_text,
)

# Strict types, as the other configs: "0.5" is not a number, true is not 1.
_STRICT = ConfigDict(extra="forbid", strict=True)


class UniversesConfig(BaseModel):
    """Upper ends of the five input universes: the largest expected ``|eps_i|``."""

    model_config = _STRICT

    eps_p1: float = Field(gt=0, le=1e3, allow_inf_nan=False, description="Sphere constraint, m^2.")
    eps_p2: float = Field(gt=0, le=1e3, allow_inf_nan=False, description="Plane constraint, m.")
    eps_o1: float = Field(gt=0, le=1e3, allow_inf_nan=False, description="Tool axis O_x, 1.")
    eps_o2: float = Field(gt=0, le=1e3, allow_inf_nan=False, description="Tool axis O_y, 1.")
    eps_q6: float = Field(gt=0, le=1e3, allow_inf_nan=False, description="q6 - q6_d, rad.")

    def as_array(self) -> NDArray[np.float64]:
        """Return the five values in input order, shape (5,)."""
        return np.array([self.eps_p1, self.eps_p2, self.eps_o1, self.eps_o2, self.eps_q6])


class OutputRangeConfig(BaseModel):
    """Range ``[rho_min, rho_max]`` of the convergence parameter (Section 4.3)."""

    model_config = _STRICT

    rho_min: float = Field(0.1, gt=0, lt=1, description="Lower end (most aggressive learning).")
    rho_max: float = Field(0.9, gt=0, lt=1, description="Upper end; also the Sugeno fallback.")

    @model_validator(mode="after")
    def _ordered(self) -> OutputRangeConfig:
        if not self.rho_min < self.rho_max:
            raise ValueError(
                f"rho_min must be below rho_max; found [{self.rho_min}, {self.rho_max}]"
            )
        return self


class MamdaniOperatorsConfig(BaseModel):
    """Operators of the ILCCfi Mamdani systems, equations (40)-(43)."""

    model_config = _STRICT

    t_norm: Literal["product"] = Field("product", description="Rule strength (40).")
    implication: Literal["product"] = Field("product", description="Implication (41).")
    aggregation: Literal["max", "sum"] = Field(
        "max", description="Aggregation (42): max (usual Mamdani) or sum."
    )
    defuzzifier: Literal["centroid"] = Field(
        "centroid", description="Defuzzification (43), exact over [rho_min, rho_max]."
    )


class SugenoOperatorsConfig(BaseModel):
    """Operators of the ILCCfu zero-order Sugeno system, equations (52)-(53)."""

    model_config = _STRICT

    t_norm: Literal["product"] = Field("product", description="Rule strength (52).")
    defuzzifier: Literal["weighted-average"] = Field(
        "weighted-average", description="Weighted average (53); rho_max where no rule fires."
    )


class MamdaniTablesConfig(BaseModel):
    """Rule-table files of ILCCfi, relative to the TOML file."""

    model_config = _STRICT

    position: str = Field(description="Table 1 grid, eps_p1 rows x eps_p2 columns.")
    orientation: str = Field(description="Table 2 grid, eps_o1 rows x eps_o2 columns.")
    q6: str = Field(description="Table 3, eps_q6 -> rho.")


class UnifiedTablesConfig(BaseModel):
    """Rule-table file of ILCCfu, relative to the TOML file."""

    model_config = _STRICT

    unified: str = Field(description="Table 4, rules over the five inputs.")


def _universes_before(value: Any) -> Any:
    if isinstance(value, str):
        if value == "baseline":
            return None
        raise ValueError(
            "expected the string 'baseline' or a table of eps_p1, eps_p2, eps_o1, eps_o2, eps_q6"
        )
    return value


class FixedRegulatorConfig(BaseModel):
    """A constant convergence parameter (cases 1, 2 and 5)."""

    model_config = _STRICT

    kind: Literal["fixed"] = Field(description="Regulator kind.")
    rho: float = Field(gt=0, lt=1, description="Convergence parameter, Theta = rho I.")


class IndependentRegulatorConfig(BaseModel):
    """ILCCfi: three Mamdani systems (position, orientation, q6)."""

    model_config = _STRICT

    kind: Literal["fuzzy-independent"] = Field(description="Regulator kind.")
    universes: UniversesConfig | None = Field(
        description="Five universe maxima, or the string 'baseline' (set from the baseline run).",
        json_schema_extra=null_as("baseline"),
    )
    output: OutputRangeConfig = Field(
        default_factory=OutputRangeConfig, description="Output range of rho."
    )
    operators: MamdaniOperatorsConfig = Field(
        default_factory=MamdaniOperatorsConfig, description="Inference operators."
    )
    tables: MamdaniTablesConfig = Field(description="Rule-table files.")

    _baseline = field_validator("universes", mode="before")(_universes_before)

    @field_serializer("universes")
    def _dump_universes(self, value: UniversesConfig | None) -> Any:
        return "baseline" if value is None else value.model_dump()


class UnifiedRegulatorConfig(BaseModel):
    """ILCCfu: one zero-order Sugeno system over the five inputs."""

    model_config = _STRICT

    kind: Literal["fuzzy-unified"] = Field(description="Regulator kind.")
    universes: UniversesConfig | None = Field(
        description="Five universe maxima, or the string 'baseline' (set from the baseline run).",
        json_schema_extra=null_as("baseline"),
    )
    output: OutputRangeConfig = Field(
        default_factory=OutputRangeConfig, description="Output range; constants are its peaks."
    )
    operators: SugenoOperatorsConfig = Field(
        default_factory=SugenoOperatorsConfig, description="Inference operators."
    )
    tables: UnifiedTablesConfig = Field(description="Rule-table file.")

    _baseline = field_validator("universes", mode="before")(_universes_before)

    @field_serializer("universes")
    def _dump_universes(self, value: UniversesConfig | None) -> Any:
        return "baseline" if value is None else value.model_dump()


RegulatorConfig = Annotated[
    FixedRegulatorConfig | IndependentRegulatorConfig | UnifiedRegulatorConfig,
    Field(discriminator="kind"),
]
"""A regulator config of any kind, tagged by ``kind`` (for configs that embed one)."""

_KINDS: dict[str, type[BaseModel]] = {
    "fixed": FixedRegulatorConfig,
    "fuzzy-independent": IndependentRegulatorConfig,
    "fuzzy-unified": UnifiedRegulatorConfig,
}


def _read_table(
    base_dir: Path,
    name: str,
    field: str,
    source: Path | None,
    text: str,
    texts: dict[str, str] | None,
) -> tuple[str, str]:
    path = Path(name)
    if not path.is_absolute():
        path = base_dir / path
    try:
        body = read_text(path, "rule table")
    except InputError as exc:
        if source is None:
            raise
        line = locate(text, ("tables", field))
        where = f"{source}:{line}" if line else str(source)
        raise InputError(f"{where}: field 'tables.{field}': {exc}") from None
    if texts is not None:
        texts[str(path)] = body
    return body, str(path)


def regulator_from_config(
    config: FixedRegulatorConfig | IndependentRegulatorConfig | UnifiedRegulatorConfig,
    base_dir: Path,
    source: Path | None = None,
    text: str = "",
    texts: dict[str, str] | None = None,
) -> Regulator:
    """Build the regulator of a validated config, reading its rule tables.

    Parameters
    ----------
    config : FixedRegulatorConfig, IndependentRegulatorConfig or UnifiedRegulatorConfig
        The validated config.
    base_dir : Path
        Directory that relative table paths start from (the TOML file's directory).
    source : Path, optional
        The TOML file, named in errors about the table paths.
    text : str
        The TOML text, to find the line of a table path in errors.
    texts : dict, optional
        If given, receives ``{table path: table text}`` for every table read (provenance).

    Returns
    -------
    Regulator
        Universes are None when the config says ``"baseline"``.

    Raises
    ------
    InputError
        If a table file is missing or malformed.
    """
    if isinstance(config, FixedRegulatorConfig):
        return FixedRegulator(rho=config.rho)
    universes = None if config.universes is None else config.universes.as_array()
    rho_min, rho_max = config.output.rho_min, config.output.rho_max
    if isinstance(config, IndependentRegulatorConfig):
        grids = {}
        for system in ("position", "orientation", "q6"):
            table = getattr(config.tables, system)
            body, name = _read_table(base_dir, table, system, source, text, texts)
            grids[system] = parse_grid_text(body, name, system)
        return IndependentFuzzyRegulator(
            position=grids["position"],
            orientation=grids["orientation"],
            q6=grids["q6"],
            universes=universes,
            rho_min=rho_min,
            rho_max=rho_max,
            aggregation=config.operators.aggregation,
        )
    body, name = _read_table(base_dir, config.tables.unified, "unified", source, text, texts)
    return UnifiedFuzzyRegulator(
        rules=parse_unified_text(body, name), universes=universes, rho_min=rho_min, rho_max=rho_max
    )


def load_regulator_config(
    path: Path | str,
) -> tuple[FixedRegulatorConfig | IndependentRegulatorConfig | UnifiedRegulatorConfig, str]:
    """Read and validate a regulator TOML file; return ``(config, text)``.

    Parameters
    ----------
    path : Path or str
        The TOML file.

    Raises
    ------
    InputError
        On a TOML syntax error, a missing or unknown ``kind`` or any invalid field; the message
        names the file, the line and the field.
    """
    path = Path(path)
    data, text = load_toml(path)
    allowed = ", ".join(repr(k) for k in _KINDS)
    kind = data.get("kind")
    if kind is None:
        raise InputError(f"{path}: field 'kind': required key is missing; allowed: {allowed}")
    if not isinstance(kind, str) or kind not in _KINDS:
        line = locate(text, ("kind",))
        where = f"{path}:{line}" if line else str(path)
        raise InputError(f"{where}: field 'kind': found {kind!r}; allowed: {allowed}")
    config = validate(_KINDS[kind], data, path, text)
    return config, text  # type: ignore[return-value]


def load_regulator(path: Path | str, texts: dict[str, str] | None = None) -> Regulator:
    """Load a regulator from its TOML file and the rule tables it names.

    Parameters
    ----------
    path : Path or str
        The TOML file; table paths in it are relative to its directory.
    texts : dict, optional
        If given, receives ``{path: text}`` of the TOML file and of every table read, for
        storing alongside a run.

    Returns
    -------
    Regulator
        A `FixedRegulator`, `IndependentFuzzyRegulator` or `UnifiedFuzzyRegulator`; fuzzy
        universes are None when the file says ``universes = "baseline"``.

    Raises
    ------
    InputError
        On any invalid field or table; the message names file, line and field or cell.
    """
    path = Path(path)
    config, text = load_regulator_config(path)
    if texts is not None:
        texts[str(path)] = text
    return regulator_from_config(config, path.parent, path, text, texts)

"""JSON Schemas of the config files (issue 14, item 8): committed, mapped, agreeing with the loader.

"The loader" here is what reads one file without opening another: the model validation of an
experiment, robot or path file (``config._toml.validate``, as ``load_experiment`` calls it),
``load_regulator_config`` and ``load_sweep``. What needs another file (one gain per URDF joint,
the regulator file existing) is beyond any schema (README, "What the schemas cannot check").
"""

from __future__ import annotations

import copy
import json
import math
import subprocess
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.cli._schema import SCHEMAS
from ilccf_cli.config import ExperimentConfig, PathConfig, RobotConfig
from ilccf_cli.config._fuzzy import load_regulator_config
from ilccf_cli.config._overrides import dump_toml
from ilccf_cli.config._toml import validate
from ilccf_cli.errors import InputError
from ilccf_cli.sweep import load_sweep

from .conftest import CONFIGS, ROOT

runner = CliRunner()
KINDS = ("experiment", "robot", "path", "regulator", "sweep")
REGENERATE = "ilccf schema --kind all --write schemas/"


def committed(kind: str) -> dict[str, Any]:
    return json.loads((ROOT / "schemas" / f"{kind}.schema.json").read_text(encoding="utf-8"))


def validator(kind: str) -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(committed(kind))


def taplo_rules() -> list[tuple[list[str], str]]:
    config = tomllib.loads((ROOT / "taplo.toml").read_text(encoding="utf-8"))
    return [(rule["include"], rule["schema"]["path"]) for rule in config["rule"]]


def mapped_configs() -> dict[Path, str]:
    """Every file a taplo.toml rule covers -> the kind of its schema."""
    out: dict[Path, str] = {}
    for patterns, schema in taplo_rules():
        kind = Path(schema).name.removesuffix(".schema.json")
        for pattern in patterns:
            for file in sorted(ROOT.glob(pattern)):
                assert file not in out, f"{file} is matched by two taplo rules"
                out[file] = kind
    return out


def loader_accepts(kind: str, data: dict[str, Any], folder: Path) -> bool:
    """True when the loader takes ``data`` as a file of ``kind`` (written as TOML in ``folder``)."""
    file = folder / f"{kind}.toml"
    text = dump_toml(data)
    file.write_text(text, encoding="utf-8")
    try:
        if kind == "regulator":
            load_regulator_config(file)
        elif kind == "sweep":
            load_sweep(file)
        else:
            model = {"experiment": ExperimentConfig, "robot": RobotConfig, "path": PathConfig}[kind]
            validate(model, tomllib.loads(text), file, text)
    except InputError:
        return False
    return True


def schema_accepts(kind: str, data: dict[str, Any]) -> bool:
    return validator(kind).is_valid(data)


def base(name: str) -> dict[str, Any]:
    return tomllib.loads((CONFIGS / name).read_text(encoding="utf-8"))


# --- the committed files ------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_committed_schema_equals_the_schema_command_output(kind: str) -> None:
    result = runner.invoke(app, ["schema", "--kind", kind])
    assert result.exit_code == 0, result.output
    text = (ROOT / "schemas" / f"{kind}.schema.json").read_text(encoding="utf-8")
    assert result.stdout == text, f"schemas/{kind}.schema.json is stale: run `{REGENERATE}`"


@pytest.mark.slow
def test_schema_write_all_regenerates_the_schemas_folder(tmp_path: Path) -> None:
    result = runner.invoke(app, ["schema", "--kind", "all", "--write", str(tmp_path)])
    assert result.exit_code == 0, result.output
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == sorted(p.name for p in (ROOT / "schemas").glob("*.schema.json"))
    for name in written:
        assert (tmp_path / name).read_text() == (ROOT / "schemas" / name).read_text(), REGENERATE


@pytest.mark.slow
def test_schema_without_kind_prints_the_experiment_schema() -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.stdout)["$id"] == "urn:ilccf:schema:experiment"


def test_schema_kind_all_without_write_is_a_one_line_error() -> None:
    result = runner.invoke(app, ["schema", "--kind", "all"])
    assert result.exit_code == 2
    assert "give --write DIR" in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_every_schema_is_a_valid_draft_2020_12_schema_with_a_urn_id(kind: str) -> None:
    schema = committed(kind)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == f"urn:ilccf:schema:{kind}"
    jsonschema.Draft202012Validator.check_schema(schema)
    assert set(SCHEMAS) == set(KINDS)


def test_taplo_maps_every_shipped_config_and_no_rule_table_to_a_schema() -> None:
    mapped = mapped_configs()
    tomls = set(CONFIGS.rglob("*.toml"))
    assert set(mapped) == tomls
    assert not any(p.suffix == ".txt" for p in mapped)
    for _, schema in taplo_rules():
        assert (ROOT / schema).is_file(), schema
    assert {mapped[p] for p in tomls if p.parent.name == "fuzzy"} == {"regulator"}


@pytest.mark.parametrize(
    "file", sorted(CONFIGS.rglob("*.toml")), ids=lambda p: str(p.relative_to(CONFIGS))
)
def test_every_shipped_config_validates_against_its_schema_and_loads(
    file: Path, tmp_path: Path
) -> None:
    kind = mapped_configs()[file]
    data = tomllib.loads(file.read_text(encoding="utf-8"))
    errors = [e.message for e in validator(kind).iter_errors(data)]
    assert errors == []
    assert loader_accepts(kind, data, tmp_path)


def test_taplo_check_passes_on_every_shipped_config() -> None:
    result = subprocess.run(["taplo", "check"], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


# --- bad and good variants, both sides ----------------------------------------------------------
def _keys(path: str | tuple[str, ...]) -> tuple[str, ...]:
    return tuple(path.split(".")) if isinstance(path, str) else path


def _set(path: str | tuple[str, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    keys = _keys(path)

    def change(data: dict[str, Any]) -> None:
        node = data
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value

    return change


def _drop(path: str | tuple[str, ...]) -> Callable[[dict[str, Any]], None]:
    keys = _keys(path)

    def change(data: dict[str, Any]) -> None:
        node = data
        for key in keys[:-1]:
            node = node[key]
        del node[keys[-1]]

    return change


CASE1 = "experiments/case1_fixed_rho025.toml"
CASE5 = "experiments/case5_fixed_rho030_noisy.toml"
CASE1_30 = "experiments/case1_fixed_rho025_30.toml"
ROBOT = "robots/ra610.toml"
PATH = "paths/circle_r20.toml"
FUZZY = "fuzzy/ilccfi_paper.toml"
SWEEP = "sweeps/case1_rho.toml"
MC = "sweeps/case5_per_link_mc.toml"

BAD = {
    "unknown key": ("experiment", CASE1, _set("learning.iteratons", 6)),
    "iterations as a string": ("experiment", CASE1, _set("learning.iterations", "6")),
    "rho out of range": ("experiment", CASE1, _set("regulator.rho", 1.5)),
    "noise counts differ": ("experiment", CASE5, _set("measurement.noise.amplitudes_rad", [1e-6])),
    "three frequencies, default two amplitudes": (
        "experiment",
        CASE5,
        lambda d: (
            _set("measurement.noise.frequencies_hz", [1.0, 2.0, 3.0])(d),
            _drop("measurement.noise.amplitudes_rad")(d),
        ),
    ),
    "bad start enum": ("experiment", CASE1, _set("learning.start", "resting")),
    "velocity = false": ("experiment", CASE1, _set("measurement.velocity", False)),
    "order = true": ("experiment", CASE1, _set("measurement.filter.order", True)),
    "filtered n_e as a string": ("experiment", CASE1_30, _set("learning.n_e", "30")),
    "dead zone inf": ("experiment", CASE1_30, _set("learning.dead_zone", math.inf)),
    "name with a final newline": ("experiment", CASE1, _set("name", "case1\n")),
    "negative effort limit": ("robot", ROBOT, _set("limits.effort_nm", [1.0, -2.0])),
    "effort limit -inf": ("robot", ROBOT, _set("limits.effort_nm", -math.inf)),
    "zero normal": ("path", PATH, _set("circle.normal", [0.0, 0.0, 0.0])),
    "circle and segments": (
        "path",
        PATH,
        _set("segments", [{"kind": "line", "to_mm": [1.0, 0.0, 0.0]}]),
    ),
    "universes another word": ("regulator", FUZZY, _set("universes", "first")),
    "rho_min as a string": ("regulator", FUZZY, _set("output.rho_min", "0.1")),
    "bad regulator kind": ("regulator", FUZZY, _set("kind", "fuzzy")),
    "bad sweep kind": ("sweep", SWEEP, _set("kind", "random")),
    "range with step and num": ("sweep", SWEEP, _set(("axes", "regulator.rho", "num"), 3)),
    "range without step or num": ("sweep", SWEEP, _drop(("axes", "regulator.rho", "step"))),
    "empty values": ("sweep", SWEEP, _set("axes", {"regulator": {"rho": []}})),
    "axes of empty tables": ("sweep", SWEEP, _set("axes", {"regulator": {}})),
    "loguniform from 0": (
        "sweep",
        MC,
        _set(
            "axes",
            {
                "robot": {
                    "uncertainty": {
                        "delta": {"distribution": "loguniform", "low": 0.0, "high": 0.1}
                    }
                }
            },
        ),
    ),
    "draws as a string": ("sweep", MC, _set("draws", "64")),
}

GOOD = {
    "velocity = true": ("experiment", CASE1, _set("measurement.velocity", True)),
    "noise: three of each": (
        "experiment",
        CASE5,
        lambda d: (
            _set("measurement.noise.frequencies_hz", [1.0, 2.0, 3.0])(d),
            _set("measurement.noise.amplitudes_rad", [0.0, 1e-6, 2e-6])(d),
        ),
    ),
    "noise: two frequencies, default amplitudes": (
        "experiment",
        CASE5,
        _drop("measurement.noise.amplitudes_rad"),
    ),
    "noise: none of either": (
        "experiment",
        CASE5,
        lambda d: (
            _set("measurement.noise.frequencies_hz", [])(d),
            _set("measurement.noise.amplitudes_rad", [])(d),
        ),
    ),
    "order = 1": ("experiment", CASE1, _set("measurement.filter.order", 1)),
    "limits with inf": (
        "robot",
        ROBOT,
        _set(
            "limits",
            {"lower_rad": -math.inf, "upper_rad": [math.inf] * 6, "effort_nm": math.inf},
        ),
    ),
    "limits and servo rate": (
        "robot",
        ROBOT,
        lambda d: (
            _set(
                "limits",
                {
                    "lower_rad": -3.0,
                    "upper_rad": [3.0] * 6,
                    "velocity_rad_s": 2.5,
                    "effort_nm": [100.0] * 6,
                },
            )(d),
            _set("servo.rate_hz", 2000.0)(d),
        ),
    ),
    "filtered: start samples": ("experiment", CASE1_30, _set("learning.start_samples", 10)),
    "fuzzy ref: floor universes": (
        "experiment",
        "experiments/case4_ilccfi_30.toml",
        _set("regulator.floor_factor", 5),
    ),
    "universes = baseline": ("regulator", FUZZY, _set("universes", "baseline")),
    "sweep axes as nested tables": (
        "sweep",
        SWEEP,
        _set("axes", {"regulator": {"rho": {"start": 0.1, "stop": 0.5, "num": 3}}}),
    ),
    "sweep set as nested tables": (
        "sweep",
        MC,
        _set("set", {"robot": {"uncertainty": {"rule": "per-link"}}}),
    ),
}


def _variant(name: str, table: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    kind, file, change = table[name]
    data = copy.deepcopy(base(file))
    change(data)
    return kind, data


@pytest.mark.parametrize("name", BAD)
def test_bad_config_is_rejected_by_both_schema_and_loader(name: str, tmp_path: Path) -> None:
    kind, data = _variant(name, BAD)
    assert not schema_accepts(kind, data), f"the schema accepts {name}"
    assert not loader_accepts(kind, data, tmp_path), f"the loader accepts {name}"


@pytest.mark.parametrize("name", GOOD)
def test_good_variant_is_accepted_by_both_schema_and_loader(name: str, tmp_path: Path) -> None:
    kind, data = _variant(name, GOOD)
    errors = [e.message for e in validator(kind).iter_errors(data)]
    assert errors == [], f"the schema refuses {name}"
    assert loader_accepts(kind, data, tmp_path), f"the loader refuses {name}"


def test_an_integer_written_as_a_float_is_refused_by_the_loader_only(tmp_path: Path) -> None:
    # JSON has one kind of number: JSON Schema's "integer" is any number with no fraction, so
    # iterations = 6.0 passes the schema; the loader wants 6 (README: what schemas cannot check).
    data = base(CASE1)
    data["learning"]["iterations"] = 6.0
    assert schema_accepts("experiment", data)
    assert not loader_accepts("experiment", data, tmp_path)


# --- every field, perturbed: the schema and the loader give the same answer -------------------
PROBES: tuple[Any, ...] = ("text", True, -1, 0, 0.5, 1e300, math.inf, -math.inf, [], {})


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
        return
    if isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, (*path, i))
    if path:
        yield path


def _replaced(data: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    node: Any = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


#: Keys of a rule between two values of one file that the loader checks and no schema can
#: (README: what the schemas cannot check); only "the schema accepts, the loader refuses" is let be.
COMPARED = {
    ("sweep", "start"): "a range's stop >= start, and at most 100000 values",
    ("sweep", "stop"): "a range's stop >= start, and at most 100000 values",
}


def _integer_as_float(node: Any, probe: Any) -> bool:
    """An int field given a whole float (6.0, 1e300): the one difference JSON Schema cannot see."""
    return type(node) is int and isinstance(probe, float) and probe.is_integer()


def _plain(value: Any) -> Any:
    """A model dump as TOML data: tuples as lists, None (a key TOML cannot write) left out."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def _every_field(kind: str, file: Path) -> dict[str, Any]:
    """The file with every field written out, defaults included (as the loader read it)."""
    data = tomllib.loads(file.read_text(encoding="utf-8"))
    if kind == "sweep":
        return _plain(load_sweep(file).spec.model_dump())
    if kind == "regulator":
        return _plain(load_regulator_config(file)[0].model_dump())
    model = {"experiment": ExperimentConfig, "robot": RobotConfig, "path": PathConfig}[kind]
    out = _plain(model.model_validate(data).model_dump())
    orientation = out.get("orientation", {})
    if "keys" in orientation:  # keys replace tool_axis, whose default the dump writes
        del orientation["tool_axis"]
    return out


def _bases() -> Iterator[Any]:
    for file in sorted(CONFIGS.rglob("*.toml")):
        name = str(file.relative_to(CONFIGS))
        yield pytest.param(file, "as written", id=f"{name}-as-written")
        yield pytest.param(file, "every field", id=f"{name}-every-field")
    # No shipped experiment uses the untruncated design: one with every field of it.
    yield pytest.param(CONFIGS / CASE1, "untruncated", id="untruncated-design-every-field")
    for name in GOOD:  # fields the shipped files leave out ([limits], start_samples, ...)
        yield pytest.param(CONFIGS / GOOD[name][1], name, id=f"good-variant-{name}")


@pytest.mark.slow
@pytest.mark.parametrize(("file", "form"), list(_bases()))
def test_schema_and_loader_agree_on_every_field_replaced_by_another_type_or_value(
    file: Path, form: str, tmp_path: Path
) -> None:
    """A new field that fails here is usually lax (``"30"`` taken as 30: give it strict=True) or
    has a validator the schema does not know (say it in the model's json_schema_extra)."""
    kind = mapped_configs()[file]
    data = tomllib.loads(file.read_text(encoding="utf-8"))
    if form == "untruncated":
        data["learning"] = {"design": "untruncated", "iterations": 2}
        data = _plain(ExperimentConfig.model_validate(data).model_dump())
    elif form == "every field":
        data = _every_field(kind, file)
    elif form in GOOD:
        kind, data = _variant(form, GOOD)
    assert validator(kind).is_valid(data) and loader_accepts(kind, data, tmp_path)
    check = validator(kind)
    disagreements = []
    for path in _leaves(data):
        node: Any = data
        for key in path:
            node = node[key]
        for probe in PROBES:
            if _integer_as_float(node, probe):
                continue
            changed = _replaced(data, path, probe)
            schema = check.is_valid(changed)
            loader = loader_accepts(kind, changed, tmp_path)
            if schema and not loader and (kind, path[-1]) in COMPARED:
                continue
            if schema != loader:
                where = ".".join(map(str, path))
                disagreements.append(f"{where} = {probe!r}: schema {schema}, loader {loader}")
    for table in _tables(data):
        node = data
        for key in table:
            node = node[key]
        changes = [(f"{key} left out", _without(data, (*table, key))) for key in node]
        changes.append(("an unknown key", _replaced(data, (*table, "unknown_key"), 1)))
        for what, changed in changes:
            schema = check.is_valid(changed)
            loader = loader_accepts(kind, changed, tmp_path)
            if schema != loader:
                where = ".".join(map(str, table)) or "(top level)"
                disagreements.append(f"{where}: {what}: schema {schema}, loader {loader}")
    assert disagreements == []


def _tables(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    if isinstance(node, dict):
        yield path
        for key, value in node.items():
            yield from _tables(value, (*path, key))


def _without(data: dict[str, Any], path: tuple[Any, ...]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    node: Any = out
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    return out


#: The keywords of JSON Schema 2020-12 that the schemas may use, and pydantic's "discriminator"
#: (OpenAPI's; validators skip it). Anything else (pydantic once wrote "gt") is checked by nobody.
KEYWORDS = {
    "$schema", "$id", "$defs", "$ref", "$comment", "title", "description", "default", "type",
    "properties", "additionalProperties", "required", "propertyNames", "minProperties", "items",
    "prefixItems", "minItems", "maxItems", "enum", "const", "anyOf", "oneOf", "allOf", "not", "if",
    "then", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum", "pattern",
    "discriminator",
}  # fmt: skip


def _subschemas(schema: Any) -> Iterator[Any]:
    if not isinstance(schema, dict):
        return
    yield schema
    for key in ("properties", "$defs"):
        for sub in schema.get(key, {}).values():
            yield from _subschemas(sub)
    for key in ("anyOf", "oneOf", "allOf", "prefixItems"):
        for sub in schema.get(key, []):
            yield from _subschemas(sub)
    for key in ("items", "not", "if", "then", "additionalProperties", "propertyNames"):
        yield from _subschemas(schema.get(key))


@pytest.mark.parametrize("kind", KINDS)
def test_no_schema_uses_a_keyword_that_json_schema_does_not_know(kind: str) -> None:
    unknown = {key for sub in _subschemas(committed(kind)) for key in sub} - KEYWORDS
    assert unknown == set()


# --- the editor's view: taplo, as Even Better TOML runs it ---------------------------------------
#: taplo reads TOML's inf, -inf and nan as JSON null, so it cannot tell -inf from inf.
TAPLO_CANNOT = {"effort limit -inf": "-inf reads as null, which stands for inf"}


@pytest.mark.slow
@pytest.mark.parametrize(("name", "good"), [(n, False) for n in BAD] + [(n, True) for n in GOOD])
def test_taplo_gives_the_loaders_answer_on_each_variant(
    name: str, good: bool, tmp_path: Path
) -> None:
    if name in TAPLO_CANNOT:
        pytest.skip(TAPLO_CANNOT[name])
    kind, data = _variant(name, GOOD if good else BAD)
    file = tmp_path / "variant.toml"
    schema = ROOT / "schemas" / f"{kind}.schema.json"
    file.write_text(f"#:schema {schema}\n" + dump_toml(data), encoding="utf-8")
    result = subprocess.run(
        ["taplo", "check", file.name], cwd=tmp_path, capture_output=True, text=True
    )
    assert (result.returncode == 0) == good, result.stderr


def test_filter_order_true_is_refused_naming_the_field_and_the_value(tmp_path: Path) -> None:
    # Literal[1, 2] took true as 1 (True == 1 in Python); the schema's enum never did.
    data = base(CASE1)
    data["measurement"]["filter"]["order"] = True
    file = tmp_path / "experiment.toml"
    file.write_text(dump_toml(data), encoding="utf-8")
    with pytest.raises(
        InputError, match=r"'measurement\.filter\.order': expected 1 or 2, found True$"
    ):
        validate(ExperimentConfig, data, file, file.read_text())

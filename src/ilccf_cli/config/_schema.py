"""JSON Schemas of the config files, generated from the pydantic models that load them.

Each schema describes one kind of file as it is written (the TOML parsed as JSON: tables are
objects), in JSON Schema draft 2020-12, with a URN as its ``$id`` (``urn:ilccf:schema:robot``;
no web host: the files are in ``schemas/``). The models are the source of truth; where the loader
accepts or refuses something that the model's generated schema does not say (a before-validator,
a model validator), the model carries the missing part as ``json_schema_extra`` or
``WithJsonSchema``, built by the helpers here, so that the schema and the loader agree both ways.

What a schema cannot check is what needs another file (one gain per URDF joint, a file that
exists, a path within reach) or a comparison between two values (``rho_min < rho_max``); the
README's config reference lists these.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import annotated_types
from pydantic import BaseModel, TypeAdapter
from pydantic.fields import FieldInfo
from pydantic.json_schema import GenerateJsonSchema, JsonSchemaValue
from pydantic.json_schema import JsonDict as PydanticJsonDict
from pydantic_core import core_schema

#: The JSON Schema dialect of every schema.
DIALECT = "https://json-schema.org/draft/2020-12/schema"

JsonDict = dict[str, Any]

#: Extra schema of a field with a ``^...$`` pattern: Python's ``re`` (which ``jsonschema`` uses)
#: lets ``$`` match before a final newline, pydantic's regex does not; no name has a newline.
NO_NEWLINE: PydanticJsonDict = {"not": {"pattern": "\n"}}

#: Extra schema of a vector that must not be zero: not every component 0 (the loader's
#: ``|v|^2 >= 1e-24`` is a ball, which no schema can draw; the zero vector is the usual mistake).
NONZERO: PydanticJsonDict = {"not": {"items": {"const": 0}}}


def schema_id(kind: str) -> str:
    """The ``$id`` of the schema of ``kind`` files: ``urn:ilccf:schema:<kind>``."""
    return f"urn:ilccf:schema:{kind}"


class FileSchemaGenerator(GenerateJsonSchema):
    """pydantic's generator, with finite floats said.

    A float of a model that refuses inf (``allow_inf_nan`` off) gets the largest finite double
    as each bound it does not set, which inf fails (TOML has inf; JSON Schema has no "finite").
    """

    def float_schema(self, schema: core_schema.FloatSchema) -> JsonSchemaValue:
        """A number; bounded by the largest finite double where inf is refused."""
        json_schema = super().float_schema(schema)
        allow = schema.get("allow_inf_nan", self._config.config_dict.get("allow_inf_nan", True))
        if not allow:
            if not {"maximum", "exclusiveMaximum"} & set(json_schema):
                json_schema["maximum"] = sys.float_info.max
            if not {"minimum", "exclusiveMinimum"} & set(json_schema):
                json_schema["minimum"] = -sys.float_info.max
        return json_schema


def file_schema(kind: str, target: Any, title: str, description: str) -> JsonDict:
    """The JSON Schema of a file validated by ``target`` (a model, or an annotated union).

    Parameters
    ----------
    kind : str
        The file kind, for the ``$id``.
    target : type or annotated type
        What the loader validates the file's data with.
    title, description : str
        The schema's title and description (shown by editors).
    """
    body = _tags_as_conditions(
        TypeAdapter(target).json_schema(schema_generator=FileSchemaGenerator)
    )
    head = {"$schema": DIALECT, "$id": schema_id(kind), "title": title, "description": description}
    return {**head, **{k: v for k, v in body.items() if k not in head}}


def _tags_as_conditions(schema: Any) -> Any:
    """Tagged unions (``oneOf`` with a ``discriminator``) as one ``if``/``then`` per tag value.

    The same files pass, but a validator that meets ``iterations = "6"`` in a ``[learning]``
    table then says so at that key, instead of "not valid under any of the schemas listed in
    'oneOf'" (every branch fails: the right one on the value, the others on the tag).
    """
    if isinstance(schema, list):
        return [_tags_as_conditions(item) for item in schema]
    if not isinstance(schema, dict):
        return schema
    out = {key: _tags_as_conditions(value) for key, value in schema.items()}
    tagged = out.pop("discriminator", None)
    if tagged is None or "oneOf" not in out or "mapping" not in tagged:
        if tagged is not None:
            out["discriminator"] = tagged
        return out
    del out["oneOf"]
    tag, mapping = tagged["propertyName"], tagged["mapping"]
    out.update(
        {
            "type": "object",
            "required": [tag],
            "properties": {tag: {"enum": list(mapping)}},
            "allOf": [
                {"if": {"properties": {tag: {"const": value}}}, "then": {"$ref": ref}}
                for value, ref in mapping.items()
            ],
        }
    )
    return out


def _max_length(field: FieldInfo) -> int:
    for item in field.metadata:
        if isinstance(item, annotated_types.MaxLen):
            return int(item.max_length)
    raise ValueError("a list compared by length needs a max_length (JSON Schema cannot compare)")


def equal_lengths(first: str, second: str) -> Callable[[JsonDict, type[BaseModel]], None]:
    """A model ``json_schema_extra``: lists ``first`` and ``second`` have equal lengths.

    JSON Schema cannot compare two lengths, but both lists are bounded (``max_length``), so the
    rule is written out as alternatives: both keys absent (when the defaults agree), one key
    given with the length of the other's default, or both given with the same length n, for
    every n up to the bound.
    """

    def extra(schema: JsonDict, model: type[BaseModel]) -> None:
        fields = model.model_fields
        default = {
            k: len(fields[k].get_default(call_default_factory=True)) for k in (first, second)
        }
        n_max = min(_max_length(fields[first]), _max_length(fields[second]))

        def length(n: int) -> JsonDict:
            return {"minItems": n, "maxItems": n}

        options: list[JsonDict] = []
        if default[first] == default[second]:
            options.append({"properties": {first: False, second: False}})
        for given, other in ((first, second), (second, first)):
            options.append(
                {"required": [given], "properties": {given: length(default[other]), other: False}}
            )
        options += [
            {"required": [first, second], "properties": {first: length(n), second: length(n)}}
            for n in range(n_max + 1)
        ]
        schema["$comment"] = (
            f"{first} and {second} have equal lengths (a left-out key has its default's length), "
            f"written out for each length up to {n_max}"
        )
        schema["anyOf"] = options

    return extra


def null_as(value: Any) -> Callable[[JsonDict], None]:
    """A field ``json_schema_extra``: the ``null`` branch of the field is written ``value``.

    For a field whose before-validator reads a sentinel as None (``universes = "baseline"``):
    TOML has no null, the file has the sentinel.
    """

    def extra(schema: JsonDict) -> None:
        schema["anyOf"] = [
            {"const": value} if branch == {"type": "null"} else branch for branch in schema["anyOf"]
        ]

    return extra

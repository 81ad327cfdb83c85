"""A small JSON Schema validator for the keywords our schemas and Foxglove's use.

``jsonschema`` is not a dependency. This checks ``type`` (a name or a list), ``properties``,
``required``, ``additionalProperties``, ``items``, ``minItems``/``maxItems``, ``enum``,
``const``, ``oneOf``, ``anyOf``, ``minimum``/``maximum``. Annotations (``title``,
``description``, ``$comment``, ``contentEncoding``, ...) are ignored; any other keyword raises,
so a schema using something unchecked never passes silently.
"""

from __future__ import annotations

from typing import Any

_ANNOTATIONS = frozenset(
    {"title", "description", "$comment", "$schema", "$id", "contentEncoding", "default"}
)
_CHECKED = frozenset(
    {
        "type",
        "properties",
        "required",
        "additionalProperties",
        "items",
        "minItems",
        "maxItems",
        "enum",
        "const",
        "oneOf",
        "anyOf",
        "minimum",
        "maximum",
    }
)


def _is_type(value: Any, name: str) -> bool:
    if name == "null":
        return value is None
    if name == "boolean":
        return isinstance(value, bool)
    if name == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if name == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if name == "string":
        return isinstance(value, str)
    if name == "array":
        return isinstance(value, list)
    if name == "object":
        return isinstance(value, dict)
    raise ValueError(f"unknown JSON Schema type {name!r}")


def _json_equal(a: Any, b: Any) -> bool:
    """JSON equality: ``false`` is not ``0`` although Python says ``False == 0``."""
    return isinstance(a, bool) == isinstance(b, bool) and a == b


def errors(value: Any, schema: dict[str, Any], path: str = "$") -> list[str]:
    """Returns every way ``value`` violates ``schema`` (empty if it is valid).

    Args:
        value: a decoded JSON value.
        schema: a JSON Schema using only the keywords listed in the module docstring.
        path: where ``value`` sits in the document, for the messages.

    Raises:
        ValueError: the schema uses a keyword this validator does not check.
    """
    unknown = set(schema) - _ANNOTATIONS - _CHECKED
    if unknown:
        raise ValueError(f"{path}: unsupported JSON Schema keywords {sorted(unknown)}")
    found: list[str] = []
    if "type" in schema:
        names = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(_is_type(value, name) for name in names):
            return [f"{path}: {value!r:.40} is not of type {schema['type']}"]
    if "const" in schema and not _json_equal(value, schema["const"]):
        found.append(f"{path}: {value!r:.40} is not {schema['const']!r}")
    if "enum" in schema and not any(_json_equal(value, item) for item in schema["enum"]):
        found.append(f"{path}: {value!r:.40} is not one of {schema['enum']}")
    if _is_type(value, "number"):
        if "minimum" in schema and value < schema["minimum"]:
            found.append(f"{path}: {value} < minimum {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            found.append(f"{path}: {value} > maximum {schema['maximum']}")
    for keyword, wanted in (("oneOf", 1), ("anyOf", None)):
        if keyword in schema:
            passing = sum(not errors(value, sub, path) for sub in schema[keyword])
            if (wanted is None and passing == 0) or (wanted is not None and passing != wanted):
                found.append(f"{path}: {value!r:.40} matches {passing} of the {keyword} schemas")
    if isinstance(value, dict):
        properties = schema.get("properties", {})
        for name in schema.get("required", []):
            if name not in value:
                found.append(f"{path}: missing required property {name!r}")
        extra = schema.get("additionalProperties", True)
        for name, item in value.items():
            if name in properties:
                found += errors(item, properties[name], f"{path}.{name}")
            elif extra is False:
                found.append(f"{path}: unexpected property {name!r}")
            elif isinstance(extra, dict):
                found += errors(item, extra, f"{path}.{name}")
    if isinstance(value, list):
        if "minItems" in schema and len(value) < schema["minItems"]:
            found.append(f"{path}: {len(value)} items < minItems {schema['minItems']}")
        if "maxItems" in schema and len(value) > schema["maxItems"]:
            found.append(f"{path}: {len(value)} items > maxItems {schema['maxItems']}")
        if "items" in schema:
            for index, item in enumerate(value):
                found += errors(item, schema["items"], f"{path}[{index}]")
    return found

"""One schema for the scenario keys, derived from their one declaration.

Each key is declared once, as a field of the scenario model (:func:`statetime.scenario.model.key`:
type, default, unit, meaning, bounds, choices). From that declaration

- :func:`read_keys` validates a TOML table's keys generically (type, finiteness, bounds, choices,
  with the file and the key path in every message and a did-you-mean for a mistyped choice); the
  parser (:mod:`statetime.scenario.load`) adds only the checks that relate keys to each other;
- :func:`json_schema` is the scenario file's JSON Schema (draft 2020-12), which ``statetime schema``
  prints for an editor's TOML language server (taplo, Even Better TOML);
- :func:`key_reference` and :func:`toml_reference` are the docs' key reference and its commented
  example file, generated when the site is built.

The keys that only a file has (the parser turns them into the model's fields: a tilt instead of a
matrix, a pulse train instead of times) are declared once too, in :data:`FILE_KEYS`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import types
import typing

from statetime.scenario.model import Scenario
from statetime.scenario.parse import Table

SCHEMA_ID = "https://statetime.invalid/scenario.schema.json"  # a name, not a place: the schema is printed


@dataclasses.dataclass(frozen=True)
class FileKey:
    """A key that only the file has: its JSON Schema, default (None: none), unit and meaning."""

    schema: dict
    default: object
    unit: str
    meaning: str


FILE_KEYS = {
    "initial.tilt_deg": FileKey({"type": "number", "minimum": -180, "maximum": 180}, 0.0, "deg",
                                "d1 tilted from n1 towards n2 (a rotation about n3), -180 .. 180; instead of dcm"),
    "pulses.start": FileKey({"type": "number"}, None, "s", "a regular train: the first pulse (with rate)"),
    "pulses.rate": FileKey({"type": "number", "exclusiveMinimum": 0}, None, "Hz",
                           "a regular train: pulses per second"),
    "pulses.count": FileKey({"type": "integer", "minimum": 0}, None, "-",
                            "a regular train: how many (default: every pulse before duration)"),
    "pulses.table": FileKey({"type": "string"}, None, "-",
                            "a CSV file t,G1,G2,G3,H1,H2,H3 (relative to the scenario file), instead of times"),
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Declared:
    """One declared key of a section: its name, kind (number, integer, string, vector, numbers,
    integers, strings, optional number; table for a section; other for a key of its own form),
    the vector size, the default (``dataclasses.MISSING``: required) and the declaration's metadata."""

    name: str
    kind: str
    size: int | None
    default: object
    meta: dict
    section: type | None = None

    @property
    def required(self) -> bool:
        return self.default is dataclasses.MISSING

    def choices(self) -> tuple[str, ...] | None:
        choices = self.meta.get("choices")
        return choices() if callable(choices) else choices


def _section(hint):
    """The section's dataclass of a hint that is one, or one or None (a model's optional section); else None."""
    if dataclasses.is_dataclass(hint):
        return hint
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = next(a for a in args if a is not type(None))
        return inner if dataclasses.is_dataclass(inner) else None
    return None


def _kind(hint) -> tuple[str, int | None]:
    if _section(hint) is not None:
        return "table", None
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is float:
        return "number", None
    if hint is int:
        return "integer", None
    if hint is str:
        return "string", None
    if origin in (typing.Union, types.UnionType) and set(args) == {float, type(None)}:
        return "optional number", None
    if origin is tuple and args and args[-1] is not Ellipsis and all(a is float for a in args):
        return "vector", len(args)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        return {float: ("numbers", None), int: ("integers", None), str: ("strings", None)}.get(args[0], ("other", None))
    return "other", None


@functools.cache
def declared(section: type) -> tuple[Declared, ...]:
    """The declared keys of a section of the scenario model, in file order."""
    hints = typing.get_type_hints(section)
    out = []
    for f in dataclasses.fields(section):
        if f.name == "source":
            continue
        kind, size = _kind(hints[f.name])
        has_factory = f.default_factory is not dataclasses.MISSING  # a section with a default
        default = None if has_factory else f.default
        out.append(Declared(f.name, kind, size, default, dict(f.metadata), _section(hints[f.name])))
    return tuple(out)


def _shown(bound) -> str:
    return str(bound) if isinstance(bound, int) else f"{bound:.3g}"


def check_bounds(t: Table, key: Declared, value) -> None:
    """Fail, naming the key, when ``value`` breaks one of its declared bounds."""
    why = f" ({key.meta['why']})" if key.meta.get("why") else ""
    for rule, broken, word in (("minimum", value < key.meta.get("minimum", value), ">="),
                               ("above", "above" in key.meta and value <= key.meta["above"], ">"),
                               ("maximum", value > key.meta.get("maximum", value), "<="),
                               ("below", "below" in key.meta and value >= key.meta["below"], "<")):  # fmt: skip
        if broken:
            t.fail(key.name, f"must be {word} {_shown(key.meta[rule])}{why}, got {value}")


def read_key(t: Table, key: Declared):
    """One declared key of table ``t``, validated from its declaration (its default when absent)."""
    given = {"required": True} if key.required else {"default": key.default}  # the parser's own "no default"
    if key.kind == "integer":
        return t.integer(key.name, **given, minimum=key.meta.get("minimum"), maximum=key.meta.get("maximum"))
    if key.kind in ("number", "optional number"):
        value = t.number(key.name, **given)
        if value is not None:
            check_bounds(t, key, value)
        return value
    if key.kind == "string":
        choices = key.choices()
        return t.choice(key.name, choices, key.default) if choices else t.string(key.name, **given)
    if key.kind == "vector":
        given = {"required": True} if key.required else {"default": list(key.default)}
        return tuple(t.vector(key.name, key.size, **given))
    if key.kind == "numbers":
        return tuple(t.number_list(key.name, list(key.default)))
    if key.kind == "integers":
        values = t.number_list(key.name, list(key.default))
        if any(v != int(v) for v in values):
            t.fail(key.name, "must list whole numbers")
        return tuple(int(v) for v in values)
    if key.kind == "strings":
        return tuple(t.string_list(key.name, list(key.default)))
    raise TypeError(f"{t.key(key.name)} has a form of its own: its section's parser reads it")


def read_keys(t: Table, section: type, *, skip: tuple[str, ...] = ()) -> dict:
    """Every declared key of ``section`` but the tables and ``skip`` (the keys of a form of their
    own, which the section's parser reads), validated from its declaration: name -> value."""
    keys = [k for k in declared(section) if k.name not in skip and k.kind not in ("table", "other")]
    return {k.name: read_key(t, k) for k in keys}


# -- the schema, the key reference and the example file, derived


def _key_schema(key: Declared) -> dict:
    if "schema" in key.meta:
        out = dict(key.meta["schema"])
    elif key.kind == "table":
        out = _table_schema(key.section, key.name)
    else:
        number = {"type": "number"}
        out = {
            "number": number, "integer": {"type": "integer"}, "string": {"type": "string"},
            "optional number": number,
            "vector": {"type": "array", "items": number, "minItems": key.size, "maxItems": key.size},
            "numbers": {"type": "array", "items": number}, "integers": {"type": "array", "items": {"type": "integer"}},
            "strings": {"type": "array", "items": {"type": "string"}},
        }.get(key.kind, {})  # fmt: skip
        out = dict(out)
        for rule, word in (("minimum", "minimum"), ("maximum", "maximum"), ("above", "exclusiveMinimum"),
                           ("below", "exclusiveMaximum")):  # fmt: skip
            if rule in key.meta:
                out[word] = key.meta[rule]
        choices = key.choices()
        if choices:
            out["enum"] = list(choices)
    unit = key.meta.get("unit", "-")
    meaning = key.meta.get("meaning", "")
    out["description"] = meaning + (f" [{unit}]" if unit != "-" else "")
    if not key.required and key.kind != "table" and key.default is not None:
        out["default"] = json.loads(json.dumps(key.default))
    return out


OPEN = "<field>"  # the key name the docs give a section's open key (``open``: the table's other keys are its entries)


def _table_schema(section: type, path: str) -> dict:
    keys = declared(section)
    opened = [k for k in keys if k.meta.get("open")]
    keys = tuple(k for k in keys if not k.meta.get("open"))
    properties = {k.name: _key_schema(k) for k in keys}
    for dotted, extra in FILE_KEYS.items():
        head, _, name = dotted.rpartition(".")
        if head == path:
            properties[name] = {**extra.schema, "description": extra.meaning + (f" [{extra.unit}]" if extra.unit != "-"
                                                                               else "")}  # fmt: skip
    out = {"type": "object", "properties": properties,
           "additionalProperties": _key_schema(opened[0]) if opened else False}  # fmt: skip
    required = [k.name for k in keys if k.required]
    if required:
        out["required"] = required
    return out


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a scenario file: every key with its type, bounds, choices,
    default and meaning (the unit in brackets). It checks each key alone; what relates keys to each
    other (a formulation's orders, pulses inside (0, duration)) the parser checks (``statetime check``)."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "statetime scenario",
        "description": "A scenario file of statetime (docs/scenarios.md): one flight, its craft, pulses and solvers.",
        **_table_schema(Scenario, ""),
    }


def _rows(section: type, prefix: str) -> list[dict]:
    out = []
    for key in declared(section):
        if key.kind == "table":
            out += _rows(key.section, f"{key.name}.")
            out += [{"key": k, "type": _json_type(e.schema), "default": e.default, "unit": e.unit,
                     "meaning": e.meaning, "rules": _rules(e.schema), "forms": True}
                    for k, e in FILE_KEYS.items() if k.startswith(f"{key.name}.")]  # fmt: skip
            continue
        schema = _key_schema(key)
        opened = bool(key.meta.get("open"))  # its entries are the table's keys, named by the model
        out.append({"key": prefix + (OPEN if opened else key.name), "type": _json_type(schema),
                    "default": None if opened else "required" if key.required else key.default,
                    "unit": key.meta.get("unit", "-"),
                    "meaning": key.meta.get("meaning", ""), "rules": _rules(schema),
                    "forms": "anyOf" in schema})  # fmt: skip
    return out


def _json_type(schema: dict) -> str:
    if "anyOf" in schema:
        return " or ".join(_json_type(s) for s in schema["anyOf"])
    if "const" in schema:
        return json.dumps(schema["const"])
    kind = schema.get("type", "-")
    if kind == "array":
        size = schema.get("minItems") if schema.get("minItems") == schema.get("maxItems") else None
        return f"array of {size or ''} {_json_type(schema.get('items', {}))}".replace("  ", " ")
    return {"number": "float", "integer": "int", "string": "str", "object": "table"}.get(kind, kind)


def _rules(schema: dict) -> str:
    parts = []
    for word, sign in (("minimum", ">="), ("exclusiveMinimum", ">"), ("maximum", "<="), ("exclusiveMaximum", "<")):
        if word in schema:
            parts.append(f"{sign} {_shown(schema[word])}")
    if "enum" in schema:
        parts.append("one of " + ", ".join(f"'{c}'" for c in schema["enum"]))
    return "; ".join(parts)


def key_reference() -> list[dict]:
    """Every scenario key, in file order: key path, type, default ("required" where there is
    none), unit, meaning and rules (bounds, choices), from the declarations and :data:`FILE_KEYS`
    (the docs' key reference and ``statetime check`` read this, so they cannot drift)."""
    return _rows(Scenario, "")


def toml_reference() -> str:
    """A scenario file with every key at its default (required keys shown as ``...``), each with its
    unit and meaning: the docs' "every key" example, generated. The keys of another form (a tilt
    instead of a matrix, a pulse train instead of times) and those empty by default (no pulses, no
    gates) are shown commented out, so that the example is a valid file once its required keys are set."""
    rows = key_reference()
    top = [r for r in rows if "." not in r["key"]]
    lines, section = [], ""
    for row in top + [r for r in rows if "." in r["key"]]:
        head, _, name = row["key"].rpartition(".")
        if head != section:
            lines += ["", f"[{head}]"]
            section = head
        default = row["default"]
        alternative = row["key"] in FILE_KEYS or default in ((), None)  # another form, or nothing: shown, not set
        if default == "required":
            text = f"{name} = ..."
        elif default is None:
            text = f"# {name} ="
        elif row["type"] == "table":  # a table of a model's own keys, as TOML's inline table
            text = f"# {name} = {{}}"
        else:
            text = ("# " if alternative else "") + f"{name} = {json.dumps(json.loads(json.dumps(default)))}"
        unit = f"{row['unit']}, " if row["unit"] != "-" else ""
        lines.append(f"{text:<36} # {unit}{row['meaning']}" + (" (required)" if default == "required" else ""))
    return "\n".join(lines).strip() + "\n"

"""Loading YAML parameter files into dataclasses, with every key checked.

``pydrake.common.yaml.yaml_load_typed`` does the typed load; before it,
:func:`parse_mapping` reads the raw document (text that is not YAML, or not a mapping, is
one line), :func:`check_keys` walks it against the schema, so that a missing or unknown
key is reported with its path (``parameters.arm.lengths: unknown key 'D8' (did you mean
'D7'?)``) at every depth, lists of dataclasses included, and :func:`check_values` names a
field whose raw value is not of its kind (a text where a number or a list belongs, which
the typed loader would split into characters or refuse without naming the field).
"""

import dataclasses
import difflib
import typing


class ParameterError(ValueError):
    """A parameter file is missing a key, has an unknown key, or a bad value."""


def parse_mapping(text, where, expected):
    """``text`` parsed as YAML (a dict; {} when empty), or ParameterError naming ``where``:
    not YAML, or not a mapping (``expected`` says what it should be)."""
    import yaml
    from pydrake.common.yaml import yaml_load

    try:
        value = yaml_load(data=text)
    except (RuntimeError, yaml.YAMLError) as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ParameterError(f"{where}: expected {expected}, received text that is not YAML ({problem}{at})") \
            from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(f"{where}: expected {expected}, received a {type(value).__name__}: "
                             f"{str(value)[:60]!r}")
    return value


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_values(schema, raw, where):
    """Raise ParameterError naming the first field of ``raw`` (a parsed mapping of ``schema``'s
    fields, whole or in part) whose value is not of the field's kind: a number, a list (of
    numbers), a mapping of a nested schema. Unknown keys are left to :func:`check_keys` or to
    the typed loader."""
    if not isinstance(raw, dict) or not dataclasses.is_dataclass(schema):
        return
    hints = typing.get_type_hints(schema)
    for key, value in raw.items():
        hint = hints.get(key)
        if hint is None:
            continue
        name = f"{where}.{key}"
        if typing.get_origin(hint) is list:
            if not isinstance(value, list):
                raise ParameterError(f"{name}: expected a list, received {value!r}")
            (item,) = typing.get_args(hint)
            if item in (float, int) and not all(_is_number(v) for v in value):
                raise ParameterError(f"{name}: expected a list of numbers, received {value!r}")
            if dataclasses.is_dataclass(item):
                for k, entry in enumerate(value):
                    check_values(item, entry, f"{name}[{k}]")
        elif hint in (float, int) and not _is_number(value):
            raise ParameterError(f"{name}: expected a number, received {value!r}")
        elif dataclasses.is_dataclass(hint):
            check_values(hint, value, name)


def check_keys(schema, raw, where):
    """Raise ParameterError naming the first missing or unknown key under ``where``."""
    hints = typing.get_type_hints(schema)
    fields = [f.name for f in dataclasses.fields(schema)]
    if not isinstance(raw, dict):
        raise ParameterError(f"{where}: expected a mapping with keys {fields}, received {raw!r}")
    missing = [name for name in fields if name not in raw]
    for name in raw:
        if name not in fields:
            close = difflib.get_close_matches(str(name), missing, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"expected one of {fields}"
            raise ParameterError(f"{where}: unknown key '{name}' ({hint})")
    if missing:
        raise ParameterError(f"{where}: missing key '{missing[0]}'")
    for name in fields:
        hint, value = hints[name], raw[name]
        if dataclasses.is_dataclass(hint):
            check_keys(hint, value, f"{where}.{name}")
        elif typing.get_origin(hint) is list:
            (item,) = typing.get_args(hint)
            if dataclasses.is_dataclass(item):
                if not isinstance(value, list):
                    raise ParameterError(f"{where}.{name}: expected a list, received {value!r}")
                for k, entry in enumerate(value):
                    check_keys(item, entry, f"{where}.{name}[{k}]")


def load_checked(schema, data, where):
    """``schema`` loaded from the YAML text ``data``; every key checked first."""
    from pydrake.common.yaml import yaml_load_typed

    raw = parse_mapping(data, where, f"a mapping of {schema.__name__}'s keys")
    check_keys(schema, raw, where)
    check_values(schema, raw, where)
    try:
        return yaml_load_typed(schema=schema, data=data, allow_schema_with_no_yaml=False)
    except RuntimeError as error:  # e.g. a value of the wrong type
        raise ParameterError(f"{where}: {error}") from None


def load_named(schema, text, path, name, override, *, kind, error):
    """The entry ``name`` of ``text``, the YAML file ``path`` (a mapping of names to ``schema``s,
    e.g. ``diagrams/scenarios.yaml``), with the YAML mapping ``override`` applied over it, loaded
    with ``yaml_load_typed`` and every key checked; ``error`` (a ParameterError subclass) naming
    what is wrong otherwise: the file, ``{kind}_name`` or ``{kind}_text``. ``kind``: "scenario",
    "campaign"."""
    from pydrake.common.yaml import yaml_load_typed

    try:
        names = parse_mapping(text, f"{kind} file {path}", f"a mapping of {kind} names to {kind}s")
        if name not in names:
            raise error(f"{kind}_name: expected one of {sorted(names)} in {path}, received {name!r}")
        check_values(schema, names[name], f"{kind} {name!r}")
        check_values(schema, parse_mapping(override, f"{kind}_text", f"a YAML mapping of {kind} fields"),
                     f"{kind}_text")
    except ParameterError as failure:
        raise error(str(failure)) from None
    try:
        loaded = yaml_load_typed(schema=schema, data=text, child_name=name)
    except (RuntimeError, ValueError, TypeError) as failure:  # an unknown key or tag: pydrake names it
        raise error(f"{kind} {name!r}: {failure}") from None
    try:
        return yaml_load_typed(schema=schema, data=override, defaults=loaded)
    except (RuntimeError, ValueError, TypeError) as failure:
        raise error(f"{kind}_text: {failure}") from None

"""Loading YAML parameter files into dataclasses, with every key checked.

``pydrake.common.yaml.yaml_load_typed`` does the typed load; before it,
:func:`check_keys` walks the raw document against the schema, so that a missing
or unknown key is reported with its path (``parameters.arm.lengths: unknown key
'D8' (did you mean 'D7'?)``) at every depth, lists of dataclasses included.
"""

import dataclasses
import difflib
import typing


class ParameterError(ValueError):
    """A parameter file is missing a key, has an unknown key, or a bad value."""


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
    from pydrake.common.yaml import yaml_load, yaml_load_typed

    try:
        raw = yaml_load(data=data)
    except RuntimeError as error:
        raise ParameterError(f"{where}: {error}") from None
    check_keys(schema, raw, where)
    try:
        return yaml_load_typed(schema=schema, data=data, allow_schema_with_no_yaml=False)
    except RuntimeError as error:  # e.g. a value of the wrong type
        raise ParameterError(f"{where}: {error}") from None

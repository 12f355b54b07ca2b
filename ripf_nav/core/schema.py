"""
Parameter schema helpers shared by every frozen parameter dataclass.

Each component (planner, offline simulation, robot, controller, ...) has one frozen dataclass
whose fields are declared with :func:`parameter`.  The field metadata carries the description,
unit, range and allowed choices; the same metadata is used by ``__post_init__`` validation, by
the CLI's ``--set NAME=VALUE`` and by the ROS nodes when they declare parameters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Optional, Sequence, Tuple, Type, TypeVar

T = TypeVar('T')


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the parameter and the value."""


def parameter(default: Any, description: str, unit: str = '', low: Optional[float] = None,
              high: Optional[float] = None, choices: Optional[Sequence[str]] = None,
              length: Optional[Sequence[int]] = None, runtime: bool = True,
              integer: bool = False) -> Any:
    """
    Declare a dataclass field with its schema metadata.

    Parameters
    ----------
    default
        Default value (immutable: a float, int, bool, str or tuple).
    description
        One line shown in ``ros2 param describe`` and ``--help``.
    unit
        Unit in brackets-free text, e.g. ``m``, ``rad/s``.
    low, high
        Inclusive bounds for numbers (each element of a tuple).
    choices
        Allowed strings.
    length
        Allowed lengths of a tuple-valued parameter.
    runtime
        True when changing the value on a running node is safe.
    integer
        True for an integer-valued parameter.

    """
    return dataclasses.field(default=default, metadata={
        'description': description, 'unit': unit, 'low': low, 'high': high,
        'choices': tuple(choices) if choices else None,
        'length': tuple(length) if length is not None else None,
        'runtime': runtime, 'integer': integer})


def _check_number(name: str, value: Any, meta: Mapping[str, Any]) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} = {value!r}: expected a number')
    if meta['integer']:
        if float(value) != int(value):
            raise ParameterError(f'{name} = {value!r}: expected an integer')
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{name} = {value!r}: must be finite')
    low, high = meta['low'], meta['high']
    if (low is not None and value < low) or (high is not None and value > high):
        raise ParameterError(f'{name} = {value!r}: must be within [{low}, {high}]')
    return value


def coerce_field(name: str, value: Any, fld: dataclasses.Field) -> Any:
    """Return ``value`` converted to the field's type, or raise :class:`ParameterError`."""
    meta = fld.metadata
    default = fld.default
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'{name} = {value!r}: expected true or false')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(f'{name} = {value!r}: expected a string')
        if meta['choices'] and value not in meta['choices']:
            raise ParameterError(
                f'{name} = {value!r}: must be one of {", ".join(meta["choices"])}')
        return value
    if isinstance(default, tuple):
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            try:
                value = tuple(value)
            except TypeError:
                raise ParameterError(f'{name} = {value!r}: expected a list') from None
        value = tuple(_check_number(name, v, meta) for v in value)
        if meta['length'] is not None and len(value) not in meta['length']:
            allowed = ' or '.join(str(n) for n in meta['length'])
            raise ParameterError(f'{name} = {list(value)!r}: expected {allowed} numbers')
        return value
    return _check_number(name, value, meta)


def validate_fields(instance: Any) -> None:
    """Coerce and validate every field of a frozen dataclass in place (for ``__post_init__``)."""
    for fld in dataclasses.fields(instance):
        value = coerce_field(fld.name, getattr(instance, fld.name), fld)
        object.__setattr__(instance, fld.name, value)


def field_map(cls: Type[Any]) -> dict:
    """Map field name to ``dataclasses.Field`` for a schema class."""
    return {f.name: f for f in dataclasses.fields(cls)}


def from_mapping(cls: Type[T], values: Mapping[str, Any], base: Optional[T] = None,
                 source: str = 'parameters') -> T:
    """Build ``cls`` from ``values`` over ``base`` (or the defaults); unknown names are errors."""
    fields = field_map(cls)
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ParameterError(f'{source}: unknown parameter {unknown[0]!r}')
    base = base if base is not None else cls()
    return dataclasses.replace(base, **dict(values))


def split_by_schema(values: Mapping[str, Any],
                    classes: Sequence[Type[Any]], source: str = 'parameters') -> Tuple[dict, ...]:
    """Split one flat mapping into one dict per schema class; unknown names are errors."""
    parts = [{} for _ in classes]
    names = [field_map(c) for c in classes]
    for key, value in values.items():
        for part, fields in zip(parts, names):
            if key in fields:
                part[key] = value
                break
        else:
            raise ParameterError(f'{source}: unknown parameter {key!r}')
    return tuple(parts)


def as_dict(instance: Any) -> dict:
    """Return a plain ``{name: value}`` with lists instead of tuples (YAML and JSON friendly)."""
    out = {}
    for fld in dataclasses.fields(instance):
        value = getattr(instance, fld.name)
        out[fld.name] = list(value) if isinstance(value, tuple) else value
    return out

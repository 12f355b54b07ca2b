"""Declare ROS parameters from the core schema dataclasses (descriptors, ranges, read-only)."""

from __future__ import annotations

import dataclasses
from typing import Any, Dict, Mapping, Optional, Type

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.node import Node
from rclpy.parameter import Parameter

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _descriptor(fld: dataclasses.Field, high_cap: Optional[float]) -> ParameterDescriptor:
    meta = fld.metadata
    default = fld.default
    unit = f' [{meta["unit"]}]' if meta['unit'] else ''
    text = meta['description'] + unit
    if meta['choices']:
        text += f' (one of: {", ".join(meta["choices"])})'
    descriptor = ParameterDescriptor(name=fld.name, description=text,
                                     read_only=not meta['runtime'])
    if isinstance(default, tuple):
        descriptor.type = (ParameterType.PARAMETER_INTEGER_ARRAY if meta['integer']
                           else ParameterType.PARAMETER_DOUBLE_ARRAY)
        if meta['low'] is not None:
            descriptor.additional_constraints = (f'each element in [{meta["low"]}, '
                                                 f'{meta["high"]}]; length '
                                                 f'{" or ".join(map(str, meta["length"]))}')
        return descriptor
    descriptor.type = _TYPES[type(default)]
    low, high = meta['low'], meta['high']
    if high_cap is not None and high is not None:
        high = min(high, high_cap)
    if low is not None and high is not None and not isinstance(default, bool):
        if meta['integer']:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    return descriptor


def declare_from_schema(node: Node, cls: Type[Any], defaults: Any = None,
                        caps: Optional[Mapping[str, float]] = None) -> Dict[str, Any]:
    """
    Declare one ROS parameter per field of ``cls``; return ``{name: value}`` as set.

    ``caps`` lowers a field's upper bound for this node (e.g. the Burger's speed limits).
    """
    defaults = defaults if defaults is not None else cls()
    values = {}
    for fld in dataclasses.fields(cls):
        default = getattr(defaults, fld.name)
        descriptor = _descriptor(fld, (caps or {}).get(fld.name))
        if isinstance(default, tuple):
            kind = (Parameter.Type.INTEGER_ARRAY if fld.metadata['integer']
                    else Parameter.Type.DOUBLE_ARRAY)
            value = ([float(v) for v in default] if kind == Parameter.Type.DOUBLE_ARRAY
                     else list(default))
            param = node.declare_parameter(fld.name, Parameter(fld.name, kind, value).value
                                           if value else kind, descriptor)
        else:
            param = node.declare_parameter(fld.name, default, descriptor)
        values[fld.name] = to_schema_value(param.value, fld)
    return values


def to_schema_value(value: Any, fld: dataclasses.Field) -> Any:
    """Convert a ROS parameter value to the schema's Python type (arrays -> tuples, None -> ())."""
    if isinstance(fld.default, tuple):
        return tuple(value) if value is not None else ()
    return value

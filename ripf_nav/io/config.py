"""
Parameter files, ``--set NAME=VALUE`` overrides and the effective parameters of a run.

Precedence (later wins): schema defaults (= ``config/planner.yaml``), the scenario's ``limits``
and ``params``, a ``--params`` file (``ripf_planner: ros__parameters:`` or ``/**``), then each
``--set``.  Unknown names and bad values raise :class:`ParameterError` naming them.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple

from ripf_nav.core.params import PlannerParams, SimulationParams
from ripf_nav.core.schema import ParameterError, split_by_schema
from ripf_nav.core.simulation.scenarios import Scenario
import yaml

NODE_NAME = 'ripf_planner'
#: ROS-level parameters a node file may carry that the planner schema does not own.
ROS_ONLY_PARAMETERS = ('use_sim_time',)


def ros_parameters_block(data: Any, source: str, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """Return the ``ros__parameters`` mapping for ``node_name`` (or ``/**``) in loaded YAML."""
    if not isinstance(data, Mapping):
        raise ParameterError(f'{source}: expected "{node_name}: ros__parameters:" at the top')
    for key in (node_name, '/' + node_name, '/**'):
        block = data.get(key)
        if isinstance(block, Mapping) and isinstance(block.get('ros__parameters'), Mapping):
            return {k: v for k, v in block['ros__parameters'].items()
                    if k not in ROS_ONLY_PARAMETERS}
    raise ParameterError(f'{source}: no "{node_name}: ros__parameters:" (or "/**") block')


def read_yaml_file(path: str) -> Any:
    """Parse the YAML file at ``path``; an unreadable or invalid file is a ParameterError."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as error:
        raise ParameterError(f'{path}: cannot read: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise ParameterError(f'{path}: not valid YAML: {str(error).splitlines()[0]}') from None


def load_parameter_file(path: str, node_name: str = NODE_NAME) -> Dict[str, Any]:
    """Read a ``ros__parameters`` YAML file into a flat ``{name: value}``."""
    return ros_parameters_block(read_yaml_file(path), str(path), node_name)


def parse_set_options(items: Iterable[str]) -> Dict[str, Any]:
    """
    Parse ``['k_att=2', 'max_accel=[1, 2]']`` to ``{'k_att': 2, 'max_accel': [1, 2]}``.

    Each value is read as YAML.
    """
    values: Dict[str, Any] = {}
    for item in items:
        name, sep, text = item.partition('=')
        if not sep or not name.strip():
            raise ParameterError(f'--set {item!r}: expected NAME=VALUE')
        try:
            values[name.strip()] = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ParameterError(f'--set {item!r}: value is not a YAML scalar or list') from None
    return values


def _apply(planner: PlannerParams, sim: SimulationParams, values: Mapping[str, Any],
           source: str) -> Tuple[PlannerParams, SimulationParams]:
    planner_values, sim_values = split_by_schema(values, (PlannerParams, SimulationParams),
                                                 source)
    return (dataclasses.replace(planner, **planner_values),
            dataclasses.replace(sim, **sim_values))


def effective_params(scenario: Optional[Scenario] = None, params_file: Optional[str] = None,
                     overrides: Optional[Mapping[str, Any]] = None
                     ) -> Tuple[PlannerParams, SimulationParams]:
    """Return the planner and simulation parameters of one offline run (precedence above)."""
    planner, sim = PlannerParams(), SimulationParams()
    if scenario is not None:
        planner, sim = _apply(planner, sim, dict(scenario.limits), f'{scenario.source}: limits')
        planner, sim = _apply(planner, sim, scenario.params, f'{scenario.source}: params')
        planner = dataclasses.replace(planner, frame_id=scenario.frame_id)
    if params_file:
        planner, sim = _apply(planner, sim, load_parameter_file(params_file), params_file)
    if overrides:
        planner, sim = _apply(planner, sim, overrides, '--set')
    return planner, sim

"""
Sweep specs (``ripf-nav sweep SPEC.yaml``, INTERFACES.md, Files): parse, validate, hash.

A spec names a ``scenario``, a ``model``, ``methods``, ``trials`` (maps per seed), ``seeds`` (a
list, or a count S meaning seeds 0..S-1), a ``grid`` (parameter name -> list of values; the
product is swept) and optional ``set`` (fixed overrides). Every grid point of every method goes
through :func:`ripf_nav.io.config.effective_params` here, so a bad value fails before any task
runs; each error is a :class:`~ripf_nav.core.schema.ParameterError` naming the file and field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from typing import Any, Dict, List, Mapping, Sequence, Tuple

from ripf_nav.core.params import METHODS, PlannerParams, SimulationParams
from ripf_nav.core.schema import as_dict, field_map, ParameterError
from ripf_nav.core.simulation.bench_runs import (bench_maps, obstacle_source_problem,
                                                 OBSTACLE_SOURCES, variations_digest,
                                                 world_variations)
from ripf_nav.core.simulation.scenarios import Scenario
from ripf_nav.core.simulation.sweep_tasks import SweepTask
from ripf_nav.core.simulation.trial_stats import maps_digest
from ripf_nav.io.config import effective_params, read_yaml_file
from ripf_nav.io.scenarios import load_scenario

SWEEP_FIELDS = ('scenario', 'model', 'obstacles', 'methods', 'trials', 'seeds', 'grid', 'set')
MODELS = ('point', 'unicycle', 'dynamics')
#: parameters a spec sets through its own fields, never through ``grid`` or ``set``
RESERVED = ('method', 'model', 'obstacles')


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec; ``grid`` keeps the order the file wrote its names in."""

    scenario_name: str
    scenario: Scenario
    model: str
    methods: Tuple[str, ...]
    trials: int
    seeds: Tuple[int, ...]
    grid: Tuple[Tuple[str, Tuple[Any, ...]], ...]
    fixed: Tuple[Tuple[str, Any], ...]
    source: str = ''
    obstacles: str = 'markers'       #: a moving scenario's obstacle source (markers or scan)

    def as_dict(self) -> Dict[str, Any]:
        """Return the canonical JSON form of the spec (what :meth:`sha256` hashes)."""
        spec = {'scenario': self.scenario_name, 'model': self.model,
                'methods': list(self.methods), 'trials': self.trials, 'seeds': list(self.seeds),
                'grid': {name: list(values) for name, values in self.grid},
                'set': dict(self.fixed)}
        if self.scenario.dynamic:        # static specs keep their key (resumable as before)
            spec['obstacles'] = self.obstacles
        return spec

    def sha256(self) -> str:
        """
        Return the resume key of an output directory: SHA-256 of what the rows depend on.

        That is the canonical spec, the effective parameters of every (method, grid point) and
        the digest of every seed's maps, so an edited scenario file (another start, goal,
        obstacle or override) gives another key even when the spec's text is unchanged.
        """
        inputs = {'spec': self.as_dict(),
                  'effective': [[as_dict(part) for part in self.effective(method, point)]
                                for method in self.methods for point in self.grid_points()],
                  'start_goal': [list(self.scenario.start), list(self.scenario.goal)],
                  'maps': [variations_digest(world_variations(self.scenario, self.trials, seed))
                           if self.scenario.dynamic else
                           maps_digest(*bench_maps(self.scenario, self.trials, seed)[2:])
                           for seed in self.seeds]}
        text = json.dumps(inputs, sort_keys=False, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()

    def grid_points(self) -> List[Tuple[Tuple[str, Any], ...]]:
        """Return every grid point in spec order (itertools.product, first name slowest)."""
        names = [name for name, _ in self.grid]
        return [tuple(zip(names, point))
                for point in itertools.product(*(values for _, values in self.grid))]

    def tasks(self) -> List[SweepTask]:
        """Return the tasks in the fixed order: method, grid point (spec order), seed."""
        tasks = []
        for method in self.methods:
            for point in self.grid_points():
                planner, sim = self.effective(method, point)
                for seed in self.seeds:
                    tasks.append(SweepTask(index=len(tasks), method=method, point=point,
                                           seed=seed, trials=self.trials,
                                           scenario=self.scenario, planner=planner, sim=sim,
                                           obstacles=self.obstacles))
        return tasks

    def effective(self, method: str, point: Sequence[Tuple[str, Any]]
                  ) -> Tuple[PlannerParams, SimulationParams]:
        """Return the planner and simulation parameters of one (method, grid point)."""
        overrides = {**dict(self.fixed), 'model': self.model, 'method': method, **dict(point)}
        return effective_params(self.scenario, None, overrides)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _scalar(value: Any) -> bool:
    return isinstance(value, (bool, int, float, str))


def parse_sweep_spec(data: Any, source: str = 'sweep spec') -> SweepSpec:
    """
    Validate loaded YAML as a sweep spec.

    Parameters
    ----------
    data
        The loaded YAML document (a mapping).
    source
        File name used in error messages.

    Returns
    -------
    SweepSpec
        The parsed spec; every (method, grid point) has passed the parameter schema.

    """
    if not isinstance(data, Mapping):
        raise ParameterError(f'{source}: expected a mapping of {", ".join(SWEEP_FIELDS)}')
    unknown = sorted(set(data) - set(SWEEP_FIELDS))
    if unknown:
        raise ParameterError(f'{source}: unknown field {unknown[0]!r} (fields: '
                             f'{", ".join(SWEEP_FIELDS)})')
    for name in ('scenario', 'methods', 'trials', 'seeds', 'grid'):
        if name not in data:
            raise ParameterError(f'{source}: missing field {name!r}')
    if not isinstance(data['scenario'], str) or not data['scenario'].strip():
        raise ParameterError(f'{source}: scenario {data["scenario"]!r}: expected a scenario '
                             'name or path')
    try:
        scenario = load_scenario(data['scenario'])
    except ValueError as error:                 # ScenarioError: the file or a field of it
        raise ParameterError(f'{source}: {error}') from None
    model = data.get('model', 'point')
    if model not in MODELS:
        raise ParameterError(f'{source}: model {model!r}: must be one of {", ".join(MODELS)}')
    obstacles = data.get('obstacles', 'markers')
    if obstacles not in OBSTACLE_SOURCES:
        raise ParameterError(f'{source}: obstacles {obstacles!r}: must be one of '
                             f'{", ".join(OBSTACLE_SOURCES)}')
    problem = obstacle_source_problem(scenario, model, obstacles)
    if problem:
        raise ParameterError(f'{source}: obstacles {obstacles}: {problem}')
    methods = data['methods']
    if isinstance(methods, str):
        methods = list(METHODS) if methods == 'all' else [methods]
    if not isinstance(methods, list) or not methods:
        raise ParameterError(f'{source}: methods {methods!r}: expected a non-empty list')
    if len(set(map(str, methods))) != len(methods):
        raise ParameterError(f'{source}: methods {methods!r}: a method is listed twice')
    trials = data['trials']
    if not _is_int(trials) or trials < 1:
        raise ParameterError(f'{source}: trials {trials!r}: expected an integer >= 1')
    seeds = data['seeds']
    if _is_int(seeds):
        if seeds < 1:
            raise ParameterError(f'{source}: seeds {seeds!r}: a count must be >= 1')
        seeds = list(range(seeds))
    if (not isinstance(seeds, list) or not seeds
            or not all(_is_int(s) and s >= 0 for s in seeds)):
        raise ParameterError(f'{source}: seeds {data["seeds"]!r}: expected a count >= 1 or a '
                             'non-empty list of integers >= 0')
    if len(set(seeds)) != len(seeds):
        raise ParameterError(f'{source}: seeds {seeds!r}: a seed is listed twice')
    grid = _parse_grid(data['grid'], source)
    fixed = data.get('set') or {}
    if not isinstance(fixed, Mapping):
        raise ParameterError(f'{source}: set {fixed!r}: expected a mapping name -> value')
    for name in fixed:
        if name in RESERVED:
            raise ParameterError(f'{source}: set {name!r}: use the spec field '
                                 f'{"methods" if name == "method" else name!r}')
    try:                                        # set's own values first, named as written
        effective_params(scenario, None, {**fixed, 'model': model})
    except ParameterError as error:
        raise ParameterError(f'{source}: set: {error}') from None
    for name in fixed:
        if name in RESERVED:
            raise ParameterError(f'{source}: set {name!r}: use the spec field '
                                 f'{"methods" if name == "method" else name!r}')
        if name in dict(grid):
            raise ParameterError(f'{source}: set {name!r}: also swept in grid')
    spec = SweepSpec(scenario_name=data['scenario'], scenario=scenario, model=model,
                     methods=tuple(str(m) for m in methods), trials=trials, seeds=tuple(seeds),
                     grid=grid, fixed=tuple((str(k), v) for k, v in fixed.items()),
                     source=source, obstacles=obstacles)
    known = set(field_map(PlannerParams)) | set(field_map(SimulationParams))
    for name in list(dict(grid)) + [k for k, _ in spec.fixed]:
        if name not in known:
            raise ParameterError(f'{source}: unknown parameter {name!r} (not a planner or '
                                 'simulation parameter)')
    for method in spec.methods:
        for point in spec.grid_points():
            try:
                spec.effective(method, point)
            except ParameterError as error:
                raise ParameterError(f'{source}: {error}') from None
    return spec


def _parse_grid(grid: Any, source: str) -> Tuple[Tuple[str, Tuple[Any, ...]], ...]:
    if grid is None:
        grid = {}
    if not isinstance(grid, Mapping):
        raise ParameterError(f'{source}: grid {grid!r}: expected a mapping name -> list')
    parsed = []
    for name, values in grid.items():
        if name in RESERVED:
            raise ParameterError(f'{source}: grid {name!r}: sweep it with the spec field '
                                 f'{"methods" if name == "method" else name!r} instead')
        if not isinstance(values, list) or not values:
            raise ParameterError(f'{source}: grid {name!r}: {values!r}: expected a non-empty '
                                 'list of values')
        if not all(_scalar(v) for v in values):
            raise ParameterError(f'{source}: grid {name!r}: {values!r}: values must be '
                                 'numbers, booleans or strings')
        if len({json.dumps(v) for v in values}) != len(values):
            raise ParameterError(f'{source}: grid {name!r}: {values!r}: a value is listed twice')
        parsed.append((str(name), tuple(values)))
    return tuple(parsed)


def load_sweep_spec(path: str) -> SweepSpec:
    """Read and validate the sweep spec YAML at ``path``."""
    return parse_sweep_spec(read_yaml_file(path), str(path))

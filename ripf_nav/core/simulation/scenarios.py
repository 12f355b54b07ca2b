"""
Scenarios: start, goal, obstacles and overrides (validated data) and seeded random dense maps.

Format (INTERFACES.md)::

    name: fixed_local_minima
    frame_id: world
    start: {x: 0.0, y: 2.0, yaw: 0.0}
    goal: {x: 5.0, y: 2.0}
    obstacles: [{x: 1.0, y: 2.8, radius: 0.2}, ...]
    # a moving obstacle: velocity [vx, vy] or path + speed + after, start_time, jitter
    #   {x: 1, y: 0, radius: 0.25, velocity: [0, 0.5], start_time: 2.0,
    #    jitter: {start_time: 0.5, speed: 0.1}}
    #   {x: 1, y: 0, radius: 0.25, path: [[1, 3], [2, 3]], speed: 0.8, after: reverse}
    walls: [[x1, y1, x2, y2], ...]            # optional segments
    person_max_accel: 2.0                     # optional: path obstacles' bound [m/s^2]
    bounds: [xmin, xmax, ymin, ymax]          # optional
    limits: {v_max: 0.22, omega_max: 2.84}    # optional, offline models only
    random: {size: [120, 120], count: 30, radius: 2.0, region: [0, 120, 0, 120],
             start_clearance: 1.0, seed: 0,   # optional; radius may be [low, high]
             near_goal: {count: 3, distance: 8.0}}   # optional, see RandomMapSpec
    params: {k_att: 0.3, ...}                 # planner and simulation overrides

Errors raise :class:`ScenarioError` naming the file, the field and the value.  Motion and
walls are described in :mod:`ripf_nav.core.simulation.world`; :attr:`Scenario.world` builds the
world.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from ripf_nav.core.simulation.walkers import PERSON_MAX_ACCEL
from ripf_nav.core.simulation.world import AFTER_MODES, ObstacleMotion, World


TOP_LEVEL_FIELDS = ('name', 'frame_id', 'start', 'goal', 'obstacles', 'bounds', 'limits',
                    'random', 'params', 'description', 'walls', 'person_max_accel')
OBSTACLE_MOTION_FIELDS = ('velocity', 'path', 'speed', 'after', 'start_time', 'jitter')


class ScenarioError(ValueError):
    """A scenario file or name is invalid; the message names the field and value."""


@dataclass(frozen=True)
class RandomMapSpec:
    """
    Generator of random circular obstacles (SPEC 9).

    Centres are i.i.d. uniform, re-drawn when a disc reaches within ``start_clearance`` of the
    start; overlap with the goal is allowed.  With ``near_goal_count`` k > 0, the last k of the
    ``count`` discs have centres uniform in the disc of radius ``near_goal_distance`` around the
    goal (not clipped to ``region``); the start clearance applies to them too (re-drawn in the
    same disc).  With k = 0 the draws are exactly those of a map without the field.
    """

    count: int
    radius: Tuple[float, float]   #: (low, high); equal for a fixed radius [m]
    region: Tuple[float, float, float, float]  #: xmin, xmax, ymin, ymax of the centres [m]
    start_clearance: float = 1.0  #: [m]
    seed: int = 0
    near_goal_count: int = 0      #: how many of the ``count`` discs are placed near the goal
    near_goal_distance: float = 0.0  #: radius of the disc around the goal they are drawn in [m]


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: start, goal, fixed obstacles, optional random generator, overrides."""

    name: str
    frame_id: str
    start: Tuple[float, float, float]
    goal: Tuple[float, float]
    centres: np.ndarray = field(repr=False)  #: (N, 2) [m]
    radii: np.ndarray = field(repr=False)    #: (N,) [m]
    bounds: Tuple[float, ...] = ()
    limits: Mapping[str, float] = field(default_factory=dict)
    random: Optional[RandomMapSpec] = None
    params: Mapping[str, Any] = field(default_factory=dict)
    source: str = ''
    #: one :class:`ObstacleMotion` or None (static) per fixed obstacle; () when all static
    motions: Tuple[Optional[ObstacleMotion], ...] = ()
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)), repr=False)  #: (W, 4)
    #: [m/s^2] bound on the path obstacles' (people's) acceleration in the world
    person_max_accel: float = PERSON_MAX_ACCEL

    @property
    def world(self) -> World:
        """Return the fixed obstacles (static or moving) and the walls as a :class:`World`."""
        return World.build(self.centres, self.radii, self.motions or None, self.walls,
                           self.person_max_accel)

    @property
    def dynamic(self) -> bool:
        """Whether any obstacle moves or there are walls (runs need the world's geometry)."""
        return bool(len(self.walls)) or any(m is not None for m in self.motions)

    def obstacles(self, trials: int = 1, seed: Optional[int] = None
                  ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the obstacles of ``trials`` maps: ``(T, N, 2)`` centres and ``(T, N)`` radii.

        Fixed obstacles are the same in every map; random ones are drawn from
        ``np.random.default_rng(seed)`` (the spec's seed by default), map after map.
        """
        centres = np.broadcast_to(self.centres, (trials,) + self.centres.shape)
        radii = np.broadcast_to(self.radii, (trials,) + self.radii.shape)
        if self.random is None:
            return centres.copy(), radii.copy()
        rng = np.random.default_rng(self.random.seed if seed is None else seed)
        random_centres, random_radii = random_obstacles(self.random, np.array(self.start[:2]),
                                                        trials, rng, np.array(self.goal))
        return (np.concatenate([centres, random_centres], axis=1),
                np.concatenate([radii, random_radii], axis=1))


def random_obstacles(spec: RandomMapSpec, start: np.ndarray, trials: int,
                     rng: np.random.Generator, goal: Optional[np.ndarray] = None
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Draw ``trials`` maps of ``spec.count`` discs; returns ``(T, N, 2)`` and ``(T, N)``.

    Centres are uniform in ``spec.region`` and radii uniform in ``spec.radius``; a disc whose
    surface comes within ``start_clearance`` of ``start`` is re-drawn (vectorised rounds).
    The ``spec.near_goal_count`` discs near ``goal`` (needed then) are drawn after all the
    others, with centres uniform in the disc of radius ``spec.near_goal_distance`` around it.
    """
    xmin, xmax, ymin, ymax = spec.region
    low = np.array([xmin, ymin])
    high = np.array([xmax, ymax])
    near = spec.near_goal_count
    if not 0 <= near <= spec.count:
        raise ValueError(f'random_obstacles: near_goal_count = {near}: need 0 to {spec.count}')
    centres, radii = _draw_clear(
        lambda size: rng.uniform(low, high, size=size + (2,)), spec, start,
        (trials, spec.count - near), rng)
    if near == 0:
        return centres, radii
    if goal is None:
        raise ValueError('random_obstacles: near_goal obstacles need the goal')
    centre = np.asarray(goal, float)

    def in_disc(size: Tuple[int, ...]) -> np.ndarray:
        # Uniform in the disc: radius sqrt(u) times the distance, angle uniform.
        u = rng.uniform(size=size + (2,))
        rho = spec.near_goal_distance * np.sqrt(u[..., 0])
        phi = 2.0 * math.pi * u[..., 1]
        return centre + np.stack([rho * np.cos(phi), rho * np.sin(phi)], axis=-1)

    near_centres, near_radii = _draw_clear(in_disc, spec, start, (trials, near), rng)
    return (np.concatenate([centres, near_centres], axis=1),
            np.concatenate([radii, near_radii], axis=1))


def _draw_clear(draw, spec: RandomMapSpec, start: np.ndarray, shape: Tuple[int, int],
                rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
    """Centres from ``draw(size)`` and uniform radii, re-drawn until clear of the start."""
    centres = draw(shape)
    radii = rng.uniform(spec.radius[0], spec.radius[1], size=shape)
    for _ in range(1000):
        bad = np.linalg.norm(centres - start, axis=-1) <= radii + spec.start_clearance
        if not bad.any():
            return centres, radii
        count = int(bad.sum())
        centres[bad] = draw((count,))
        radii[bad] = rng.uniform(spec.radius[0], spec.radius[1], size=count)
    raise ScenarioError('random: cannot place obstacles away from the start; '
                        'shrink start_clearance or radius')


# --------------------------------------------------------------------------- parsing


def _number(where: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f'{where} = {value!r}: expected a number')
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f'{where} = {value!r}: must be finite')
    if positive and value <= 0.0:
        raise ScenarioError(f'{where} = {value!r}: must be > 0')
    if nonneg and value < 0.0:
        raise ScenarioError(f'{where} = {value!r}: must be >= 0')
    return value


def _mapping(where: str, value: Any, required: Tuple[str, ...],
             optional: Tuple[str, ...] = ()) -> Dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ScenarioError(f'{where} = {value!r}: expected a mapping with '
                            f'{", ".join(required)}')
    unknown = sorted(set(value) - set(required) - set(optional))
    if unknown:
        raise ScenarioError(f'{where}.{unknown[0]}: unknown field')
    for key in required:
        if key not in value:
            raise ScenarioError(f'{where}.{key}: missing')
    return dict(value)


def _number_list(where: str, value: Any, lengths: Tuple[int, ...]) -> Tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) not in lengths:
        raise ScenarioError(f'{where} = {value!r}: expected a list of '
                            f'{" or ".join(map(str, lengths))} numbers')
    return tuple(_number(f'{where}[{i}]', v) for i, v in enumerate(value))


def _parse_random(where: str, value: Any) -> RandomMapSpec:
    spec = _mapping(where, value, ('count', 'radius'),
                    ('size', 'region', 'start_clearance', 'seed', 'near_goal'))
    count = spec['count']
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise ScenarioError(f'{where}.count = {count!r}: expected an integer >= 0')
    radius = spec['radius']
    if isinstance(radius, (list, tuple)):
        low, high = _number_list(f'{where}.radius', radius, (2,))
        if low <= 0.0 or high < low:
            raise ScenarioError(f'{where}.radius = {list(radius)!r}: need 0 < low <= high')
    else:
        low = high = _number(f'{where}.radius', radius, positive=True)
    if 'region' in spec:
        region = _number_list(f'{where}.region', spec['region'], (4,))
    elif 'size' in spec:
        width, height = _number_list(f'{where}.size', spec['size'], (2,))
        region = (0.0, width, 0.0, height)
    else:
        raise ScenarioError(f'{where}: needs size or region')
    if region[0] >= region[1] or region[2] >= region[3]:
        raise ScenarioError(f'{where}.region = {list(region)!r}: need xmin < xmax, ymin < ymax')
    seed = spec.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f'{where}.seed = {seed!r}: expected an integer >= 0')
    clearance = _number(f'{where}.start_clearance', spec.get('start_clearance', 1.0),
                        nonneg=True)
    near_count, near_distance = 0, 0.0
    if spec.get('near_goal') is not None:
        near = _mapping(f'{where}.near_goal', spec['near_goal'], ('count', 'distance'))
        near_count = near['count']
        if (isinstance(near_count, bool) or not isinstance(near_count, int)
                or not 0 <= near_count <= count):
            raise ScenarioError(f'{where}.near_goal.count = {near_count!r}: expected an integer '
                                f'from 0 to count ({count})')
        near_distance = _number(f'{where}.near_goal.distance', near['distance'], positive=True)
    return RandomMapSpec(count=count, radius=(low, high), region=region,
                         start_clearance=clearance, seed=seed, near_goal_count=near_count,
                         near_goal_distance=near_distance)


def parse_scenario(data: Any, source: str = '<scenario>') -> Scenario:
    """Validate a scenario mapping (already loaded from YAML) and return a :class:`Scenario`."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f'{source}: expected a mapping at the top level, got {data!r}')
    unknown = sorted(set(data) - set(TOP_LEVEL_FIELDS))
    if unknown:
        raise ScenarioError(f'{source}: {unknown[0]}: unknown field')
    for key in ('name', 'start', 'goal'):
        if key not in data:
            raise ScenarioError(f'{source}: {key}: missing')
    name = data['name']
    if not isinstance(name, str) or not name:
        raise ScenarioError(f'{source}: name = {name!r}: expected a non-empty string')
    frame_id = data.get('frame_id', 'world')
    if not isinstance(frame_id, str) or not frame_id:
        raise ScenarioError(f'{source}: frame_id = {frame_id!r}: expected a non-empty string')
    start = _mapping(f'{source}: start', data['start'], ('x', 'y'), ('yaw',))
    start_pose = (_number(f'{source}: start.x', start['x']),
                  _number(f'{source}: start.y', start['y']),
                  _number(f'{source}: start.yaw', start.get('yaw', 0.0)))
    goal = _mapping(f'{source}: goal', data['goal'], ('x', 'y'))
    goal_xy = (_number(f'{source}: goal.x', goal['x']), _number(f'{source}: goal.y', goal['y']))
    obstacles = data.get('obstacles') or []
    if not isinstance(obstacles, list):
        raise ScenarioError(f'{source}: obstacles = {obstacles!r}: expected a list')
    centres, radii = [], []
    motions: List[Optional[ObstacleMotion]] = []
    for i, item in enumerate(obstacles):
        where = f'{source}: obstacles[{i}]'
        obstacle = _mapping(where, item, ('x', 'y', 'radius'), OBSTACLE_MOTION_FIELDS)
        centres.append((_number(f'{where}.x', obstacle['x']),
                        _number(f'{where}.y', obstacle['y'])))
        radii.append(_number(f'{where}.radius', obstacle['radius'], positive=True))
        motions.append(_parse_motion(where, obstacle, centres[-1]))
    walls = _parse_walls(f'{source}: walls', data.get('walls'))
    bounds: Tuple[float, ...] = ()
    if data.get('bounds') is not None:
        bounds = _number_list(f'{source}: bounds', data['bounds'], (4,))
        if bounds[0] >= bounds[1] or bounds[2] >= bounds[3]:
            raise ScenarioError(f'{source}: bounds = {list(bounds)!r}: need xmin < xmax and '
                                'ymin < ymax')
    limits: Dict[str, float] = {}
    if data.get('limits') is not None:
        raw = _mapping(f'{source}: limits', data['limits'], (), ('v_max', 'omega_max'))
        limits = {k: _number(f'{source}: limits.{k}', v, positive=True) for k, v in raw.items()}
    random_spec = None
    if data.get('random') is not None:
        random_spec = _parse_random(f'{source}: random', data['random'])
    params = data.get('params') or {}
    if not isinstance(params, Mapping):
        raise ScenarioError(f'{source}: params = {params!r}: expected a mapping')
    accel = _number(f'{source}: person_max_accel',
                    data.get('person_max_accel', PERSON_MAX_ACCEL), positive=True)
    return Scenario(name=name, frame_id=frame_id, start=start_pose, goal=goal_xy,
                    centres=np.array(centres, float).reshape(-1, 2),
                    radii=np.array(radii, float).reshape(-1), bounds=bounds, limits=limits,
                    random=random_spec, params=dict(params), source=source,
                    motions=tuple(motions) if any(m is not None for m in motions) else (),
                    walls=walls, person_max_accel=accel)


def _parse_motion(where: str, obstacle: Mapping[str, Any], centre: Tuple[float, float]
                  ) -> Optional[ObstacleMotion]:
    """Validate an obstacle's motion fields (``velocity`` or ``path`` + ``speed``)."""
    present = [k for k in OBSTACLE_MOTION_FIELDS if k in obstacle]
    if not present:
        return None
    if 'velocity' in obstacle and 'path' in obstacle:
        raise ScenarioError(f'{where}: velocity and path: give one of them')
    if 'velocity' not in obstacle and 'path' not in obstacle:
        raise ScenarioError(f'{where}.{present[0]} = {obstacle[present[0]]!r}: needs velocity '
                            'or path')
    start_time = _number(f'{where}.start_time', obstacle.get('start_time', 0.0), nonneg=True)
    jitter = obstacle.get('jitter') or {}
    jitter = _mapping(f'{where}.jitter', jitter, (), ('start_time', 'speed'))
    jitter_start = _number(f'{where}.jitter.start_time', jitter.get('start_time', 0.0),
                           nonneg=True)
    jitter_speed = _number(f'{where}.jitter.speed', jitter.get('speed', 0.0), nonneg=True)
    if jitter_speed >= 1.0:
        raise ScenarioError(f'{where}.jitter.speed = {jitter_speed!r}: must be < 1 (relative)')
    common = {'start_time': start_time, 'jitter_start_time': jitter_start,
              'jitter_speed': jitter_speed}
    if 'velocity' in obstacle:
        for key in ('speed', 'after'):
            if key in obstacle:
                raise ScenarioError(f'{where}.{key} = {obstacle[key]!r}: only with path '
                                    '(velocity sets the speed)')
        velocity = _number_list(f'{where}.velocity', obstacle['velocity'], (2,))
        return ObstacleMotion(velocity=velocity, **common)
    path = obstacle['path']
    if not isinstance(path, (list, tuple)) or not path:
        raise ScenarioError(f'{where}.path = {path!r}: expected a list of [x, y] points')
    points = tuple(_number_list(f'{where}.path[{j}]', p, (2,)) for j, p in enumerate(path))
    if 'speed' not in obstacle:
        raise ScenarioError(f'{where}.speed: missing (a path needs a speed in m/s)')
    speed = _number(f'{where}.speed', obstacle['speed'], positive=True)
    after = obstacle.get('after', 'stop')
    if after not in AFTER_MODES:
        raise ScenarioError(f'{where}.after = {after!r}: expected one of '
                            f'{", ".join(AFTER_MODES)}')
    route = np.array((centre,) + points)
    if not np.any(np.hypot(*np.diff(route, axis=0).T) > 0.0):
        raise ScenarioError(f'{where}.path = {[list(p) for p in points]!r}: has zero length '
                            '(every point is the start)')
    return ObstacleMotion(path=points, speed=speed, after=after, **common)


def _parse_walls(where: str, value: Any) -> np.ndarray:
    """Validate ``walls: [[x1, y1, x2, y2], ...]`` (segments of positive length)."""
    if value is None:
        return np.zeros((0, 4))
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f'{where} = {value!r}: expected a list of [x1, y1, x2, y2]')
    walls = [_number_list(f'{where}[{i}]', w, (4,)) for i, w in enumerate(value)]
    for i, (x1, y1, x2, y2) in enumerate(walls):
        if x1 == x2 and y1 == y2:
            raise ScenarioError(f'{where}[{i}] = {[x1, y1, x2, y2]!r}: has zero length')
    return np.array(walls, float).reshape(-1, 4)

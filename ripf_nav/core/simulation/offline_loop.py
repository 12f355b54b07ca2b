"""
Offline closed-loop runs of the planner (Algorithm 1, SPEC 7), batched over trials.

Motion models: ``point`` moves a fixed step along F/|F| each cycle (SPEC 9); ``unicycle``
integrates (1) exactly over ``dt`` under the saturated command (17).  Each cycle's segment is
checked for events: entering the goal disc (success) or an obstacle disc inflated by the robot
radius (collision), whichever comes first along the segment; no event within ``max_cycles`` is a
timeout.  Trials are a leading axis ``T``; the only Python loop is over cycles.

A moving world (:class:`ripf_nav.core.simulation.world.WorldBatch`: moving obstacles, walls) is
optional: cycle k runs at time k dt (every model, the point model too).  The planner sees the world
as the planner node would: through 10 Hz ``obstacles`` lists (:class:`MarkerObserver`: each disc
where it was at the last list, velocities estimated from the lists by
:func:`ripf_nav.core.perception.obstacle_tracks.update_tracks`) or through the simulated LiDAR
(:class:`~ripf_nav.core.simulation.scan_sensor.ScanSensor`, scan tracks), and each wall as the
nearest circle of its chain.  With
``moving_obstacles: predict`` the discs are moved on to the cycle's time and then to their
points of closest approach (:func:`ripf_nav.core.perception.prediction.predicted_obstacles`, the
robot's velocity from its last command) before the unchanged kernel :func:`plan_cycle` sees them.
The unicycle and dynamics models then apply the node's safety layers, the goal-approach limit
and the clearance guard (:mod:`ripf_nav.core.safety.guard`), as ``NavigationSession`` does, and
last, with ``safety_filter``, the passive-safety filter (:class:`_SafetyLayer`: the batched
kernel of :mod:`ripf_nav.core.safety.passive_filter` on the true pose, the speed estimated from
the poses, the obstacles as perceived with their age, the wall chains).  A
collision is the robot body touching a true disc (both moving linearly over the cycle) or a
wall segment, and the clearance is measured at each cycle's end against each disc where it is
then.  Without a world nothing changes: the static loop below is kept as it was (the
benchmarks' numbers), and the moving loop, :func:`_simulate_world`, is its sibling rather than
a branch inside it.

The module is over 400 lines because the two loops, the two ways the world loop's planner
perceives the world (obstacle lists, scans) and the filter's view of it belong together: each
is a few dozen lines that only that loop calls.
"""

from __future__ import annotations

from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from ripf_nav.core.params import PlannerParams, safety_params, SimulationParams
from ripf_nav.core.perception.obstacle_tracks import TrackTable, walked_times
from ripf_nav.core.perception.obstacle_view import list_view, track_list
from ripf_nav.core.perception.prediction import predicted_obstacles
from ripf_nav.core.planning.batched_kernel import CycleResult, initial_state, plan_cycle
from ripf_nav.core.planning.escape import cycle_time
from ripf_nav.core.safety.filter_batched_kernel import safety_filter_batch
from ripf_nav.core.safety.filter_scalar_kernel import SafetyFilter
from ripf_nav.core.safety.guard import clearance_guard_batch, goal_approach_limit_batch
from ripf_nav.core.safety.passive_filter import (BatchFilterResult, Obstacles, SAFETY_STATES,
                                                 tracked_obstacles)
from ripf_nav.core.simulation.scan_sensor import ScanSensor
from ripf_nav.core.simulation.world import segment_entry, WorldBatch

SUCCESS, COLLISION, TIMEOUT, RUNNING = 0, 1, 2, 3
#: CrowdNav's discomfort distance: robot body within this of a person's surface [m]
DISCOMFORT_DISTANCE = 0.2
OUTCOME_NAMES = ('success', 'collision', 'timeout', 'running')


class RunResult(NamedTuple):
    """Per-trial results of :func:`simulate`; arrays have a leading trial axis ``T``."""

    outcome: np.ndarray        #: (T,) SUCCESS, COLLISION or TIMEOUT
    path_length: np.ndarray    #: (T,) length travelled up to the event [m]
    cycles: np.ndarray         #: (T,) control cycles until the event (max_cycles on timeout)
    final_position: np.ndarray  #: (T, 2) position at the event or at the timeout [m]
    min_clearance: np.ndarray  #: (T,) min distance robot body - obstacle surface [m]
    trace: Optional[Dict[str, np.ndarray]]  #: per-cycle records (``record=True``), time first
    #: (T,) in a moving world: the collision happened while the robot stood (< 0.02 m/s)
    stationary: Optional[np.ndarray] = None
    #: (T,) in a moving world: min robot body - person surface [m] (people: moving obstacles)
    person_clearance: Optional[np.ndarray] = None
    #: (T,) in a moving world: cycles that ended within DISCOMFORT_DISTANCE of a person [s]
    discomfort_time: Optional[np.ndarray] = None
    #: (T, 4) with the safety filter (moving world, unicycle or dynamics): cycles in each
    #: state of SAFETY_STATES (free, slowed, braking, yielding); None without it
    safety_states: Optional[np.ndarray] = None


def segment_distance(start: np.ndarray, step: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Minimum distance from each centre ``(T, N, 2)`` to the segment ``start + [0, 1] step``."""
    rel = centres - start[:, None, :]
    a = np.einsum('ti,ti->t', step, step)[:, None]
    with np.errstate(invalid='ignore', divide='ignore'):
        t = np.where(a > 0.0, np.einsum('tni,ti->tn', rel, step) / a, 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = start[:, None, :] + t[..., None] * step[:, None, :]
    return np.linalg.norm(centres - closest, axis=-1)


def point_motion(pose: np.ndarray, cycle: CycleResult, sim: SimulationParams) -> np.ndarray:
    """
    Point model (SPEC 9): p <- p + s F/|F|; heading follows the step; no move when F = 0.

    s is ``sim.step``, shortened to the cycle's ``free_distance`` (ri-apf-plus safe step; inf
    for the other methods).  This is the planner's motion, not the collision judge.
    """
    norm = np.linalg.norm(cycle.force, axis=-1)
    moving = (norm > 0.0) & np.isfinite(norm)
    unit = np.where(moving[:, None], cycle.force / np.where(moving, norm, 1.0)[:, None], 0.0)
    heading = np.where(moving, np.arctan2(unit[:, 1], unit[:, 0]), pose[:, 2])
    step = np.minimum(sim.step, np.reshape(cycle.free_distance, -1))
    return np.column_stack([pose[:, :2] + step[:, None] * unit, heading])


def unicycle_motion(pose: np.ndarray, cycle: CycleResult, sim: SimulationParams) -> np.ndarray:
    """Unicycle (1) driven by (17), integrated exactly over ``dt`` (arcs of constant v, omega)."""
    v, omega = cycle.command[:, 0], cycle.command[:, 1]
    theta = pose[:, 2]
    dtheta = omega * sim.dt
    small = np.abs(dtheta) < 1e-9
    safe = np.where(small, 1.0, omega)
    dx = np.where(small, v * sim.dt * np.cos(theta + 0.5 * dtheta),
                  v / safe * (np.sin(theta + dtheta) - np.sin(theta)))
    dy = np.where(small, v * sim.dt * np.sin(theta + 0.5 * dtheta),
                  -v / safe * (np.cos(theta + dtheta) - np.cos(theta)))
    return np.column_stack([pose[:, 0] + dx, pose[:, 1] + dy, theta + dtheta])


MOTION_MODELS: Dict[str, Callable[[np.ndarray, CycleResult, SimulationParams], np.ndarray]] = {
    'point': point_motion,
    'unicycle': unicycle_motion,
}

MotionFunction = Callable[[np.ndarray, CycleResult, SimulationParams], np.ndarray]


def simulate(start: np.ndarray, goal: np.ndarray, centres: np.ndarray, radii: np.ndarray,
             params: PlannerParams, sim: SimulationParams, record: bool = False,
             motion: Optional[MotionFunction] = None,
             world: Optional[WorldBatch] = None,
             sensor: Optional['ScanSensor'] = None) -> RunResult:
    """
    Run ``T`` independent trials of planner + motion model until each has an event.

    Parameters
    ----------
    start
        ``(T, 3)`` start poses x, y, yaw [m, m, rad].
    goal
        ``(T, 2)`` goals [m].
    centres, radii
        ``(T, N, 2)`` and ``(T, N)`` obstacles [m].
    params, sim
        Planner and simulation parameters (``sim.model`` picks the motion model unless
        ``motion`` is given).
    record
        Keep per-cycle positions, commands and force magnitudes in ``RunResult.trace``.
    motion
        A ``motion(pose, cycle, sim) -> new_pose`` function (e.g. the dynamics model).
    world
        Moving obstacles and walls of each trial; ``centres`` and ``radii`` are then unused.
    sensor
        With ``world``: the planner sees only what this :class:`ScanSensor` (one trial) or
        :class:`ripf_nav.core.simulation.scan_batch.BatchScanSensor` (every trial) reports,
        not the world's obstacles (collisions are still judged against the world).

    """
    if world is not None:
        return _simulate_world(start, goal, world, params, sim, record, motion, sensor)
    pose = np.array(start, dtype=float, copy=True)
    goal = np.asarray(goal, float)
    centres = np.asarray(centres, float)
    radii = np.asarray(radii, float)
    trials = pose.shape[0]
    move = motion if motion is not None else MOTION_MODELS[sim.model]
    inflated = radii + params.robot_radius

    outcome = np.full(trials, RUNNING)
    length = np.zeros(trials)
    cycles = np.zeros(trials, dtype=np.int64)
    clearance = np.full(trials, np.inf)
    if centres.shape[1]:
        clearance = (np.linalg.norm(pose[:, None, :2] - centres, axis=-1) - inflated).min(-1)
    start_collides = (clearance <= 0.0)
    start_at_goal = np.linalg.norm(goal - pose[:, :2], axis=-1) <= params.goal_tolerance
    outcome[start_collides] = COLLISION
    outcome[start_at_goal & ~start_collides] = SUCCESS

    state = initial_state(params, (trials,))
    trace: Dict[str, List[np.ndarray]] = {'position': [pose[:, :2].copy()], 'yaw': [],
                                          'command': [], 'attractive': [], 'repulsive': [],
                                          'alpha': []}
    tau = cycle_time(params, sim)   # the ri-apf-plus escape's clock
    for k in range(sim.max_cycles):
        running = outcome == RUNNING
        if not running.any():
            break
        state, cycle = plan_cycle(state, pose[:, :2], pose[:, 2], goal, centres, radii,
                                  params, dt=sim.dt if sim.model != 'point' else None,
                                  now=k * tau)
        new_pose = move(pose, cycle, sim)
        step = new_pose[:, :2] - pose[:, :2]

        goal_t = segment_entry(pose[:, :2], step, goal[:, None, :],
                               np.full((trials, 1), params.goal_tolerance))[:, 0]
        if centres.shape[1]:
            obstacle_t = segment_entry(pose[:, :2], step, centres, inflated).min(-1)
        else:
            obstacle_t = np.full(trials, np.inf)
        event_t = np.minimum(goal_t, obstacle_t)
        travelled = np.minimum(event_t, 1.0)
        length = np.where(running, length + travelled * np.linalg.norm(step, axis=-1), length)
        if centres.shape[1]:
            seg_clear = (segment_distance(pose[:, :2], travelled[:, None] * step, centres)
                         - inflated).min(-1)
            clearance = np.where(running, np.minimum(clearance, seg_clear), clearance)
        cycles = np.where(running, cycles + 1, cycles)
        hit = running & np.isfinite(event_t)
        event_pose = pose.copy()
        event_pose[:, :2] = pose[:, :2] + travelled[:, None] * step
        event_pose[:, 2] = new_pose[:, 2]
        outcome = np.where(hit & (obstacle_t <= goal_t), COLLISION,
                           np.where(hit, SUCCESS, outcome))
        pose = np.where(running[:, None], np.where(hit[:, None], event_pose, new_pose), pose)
        if record:
            trace['position'].append(pose[:, :2].copy())
            trace['yaw'].append(pose[:, 2].copy())
            trace['command'].append(cycle.command)
            trace['attractive'].append(np.linalg.norm(cycle.rotated_attractive, axis=-1))
            trace['repulsive'].append(np.linalg.norm(cycle.repulsive, axis=-1))
            trace['alpha'].append(cycle.alpha)
    outcome = np.where(outcome == RUNNING, TIMEOUT, outcome)
    return RunResult(outcome=outcome, path_length=length, cycles=cycles,
                     final_position=pose[:, :2].copy(), min_clearance=clearance,
                     trace={k: np.array(v) for k, v in trace.items()} if record else None)


#: Below this speed over its last cycle [m/s] a robot that is hit was standing (issue 11).
STATIONARY_SPEED = 0.02

#: Rate [Hz] of the ``obstacles`` lists the simulated robot publishes for a moving world.
OBSTACLE_RATE = 10.0


def _simulate_world(start: np.ndarray, goal: np.ndarray, world: WorldBatch,
                    params: PlannerParams, sim: SimulationParams, record: bool,
                    motion: Optional[MotionFunction], sensor: Optional['ScanSensor'] = None
                    ) -> RunResult:
    """:func:`simulate` in a moving world (cycle k at time k dt); see the module docstring."""
    pose = np.array(start, dtype=float, copy=True)
    goal = np.asarray(goal, float)
    trials = pose.shape[0]
    move = motion if motion is not None else MOTION_MODELS[sim.model]
    robot = params.robot_radius
    outcome = np.full(trials, RUNNING)
    length = np.zeros(trials)
    cycles = np.zeros(trials, dtype=np.int64)
    stationary = np.zeros(trials, bool)
    now = world.centres_at(0.0)
    clearance, person_clearance = world.clearance(pose[:, :2], now, robot)
    discomfort = np.zeros(trials)
    start_collides = clearance <= 0.0
    start_at_goal = np.linalg.norm(goal - pose[:, :2], axis=-1) <= params.goal_tolerance
    outcome[start_collides] = COLLISION
    outcome[start_at_goal & ~start_collides] = SUCCESS
    state = initial_state(params, (trials,))
    trace: Dict[str, List[np.ndarray]] = {'position': [pose[:, :2].copy()], 'yaw': [],
                                          'command': [], 'attractive': [], 'repulsive': [],
                                          'alpha': [], 'obstacles': [now]}
    observer = (MarkerObserver(world, tracker=params.obstacle_tracker) if sensor is None
                else None)
    if sensor is not None and hasattr(sensor, 'follow'):
        sensor.follow(params)
    speed = np.zeros(trials)            # the last command's v, for the robot's velocity
    tau = cycle_time(params, sim)   # the ri-apf-plus escape's clock
    safety = (_SafetyLayer(world, trials, params, sim, lidar=sensor is not None)
              if sim.model != 'point' and params.safety_filter else None)
    if safety is not None and record:
        trace.update(safety=[], safety_in=[], measured_v=[])
    for k in range(sim.max_cycles):
        running = outcome == RUNNING
        if not running.any():
            break
        time = k * sim.dt
        if sensor is None:
            seen, velocities = observer(time, params.moving_obstacles == 'predict')
        elif hasattr(sensor, 'observe_batch'):       # scan_batch.BatchScanSensor: T trials
            seen, radii, velocities = sensor.observe_batch(time, pose, running,
                                                           params.distance_mode,
                                                           params.moving_obstacles == 'predict')
        else:
            seen, radii, velocities = sensor.observe(time, pose[0], params.distance_mode,
                                                     params.moving_obstacles == 'predict')
        discs = seen
        if params.moving_obstacles == 'predict':
            own = speed[:, None] * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
            discs = predicted_obstacles(pose[:, :2], own, seen, velocities,
                                        params.prediction_horizon)
        if sensor is None:
            centres, radii = world.planner_obstacles(discs, pose[:, :2])
        else:
            centres = discs
        guard_centres, guard_radii = centres, radii
        if discs is not seen:
            guard_centres, guard_radii = (world.planner_obstacles(seen, pose[:, :2])
                                          if sensor is None else (seen, radii))
        state, cycle = plan_cycle(state, pose[:, :2], pose[:, 2], goal, centres, radii,
                                  params, dt=sim.dt if sim.model != 'point' else None,
                                  now=k * tau)
        if sim.model != 'point':
            cycle = _guarded(cycle, pose, goal, centres, radii, guard_centres, guard_radii,
                             params)
            if safety is not None:
                guarded = cycle.command
                if sensor is None:
                    view = (observer.positions, world.radii, velocities,
                            time - observer.stamp, True, None, observer.walked_since(time),
                            observer.sigmas.reshape(world.trials, -1))
                else:
                    view = sensor.filter_view(time)
                cycle = cycle._replace(command=safety(cycle.command, pose, running, *view))
                if record:
                    trace['safety'].append(safety.last.state)
                    trace['safety_in'].append(guarded)
                    trace['measured_v'].append(safety.measured_v.copy())
            state = state._replace(previous_command=cycle.command)
            speed = cycle.command[:, 0]
        new_pose = move(pose, cycle, sim)
        step = new_pose[:, :2] - pose[:, :2]
        after = world.centres_at((k + 1) * sim.dt)
        goal_t = segment_entry(pose[:, :2], step, goal[:, None, :],
                               np.full((trials, 1), params.goal_tolerance))[:, 0]
        obstacle_t = world.entry(pose[:, :2], step, now, after, robot)
        event_t = np.minimum(goal_t, obstacle_t)
        travelled = np.minimum(event_t, 1.0)
        length = np.where(running, length + travelled * np.linalg.norm(step, axis=-1), length)
        event_pose = pose.copy()
        event_pose[:, :2] = pose[:, :2] + travelled[:, None] * step
        event_pose[:, 2] = new_pose[:, 2]
        at_event = now + travelled[:, None, None] * (after - now)
        measured, near_person = world.clearance(event_pose[:, :2], at_event, robot)
        # the contact itself is clearance 0 (the sample may straddle it by rounding)
        contact = np.isfinite(obstacle_t) & (obstacle_t <= goal_t)
        measured = np.where(contact, np.minimum(measured, 0.0), measured)
        clearance = np.where(running, np.minimum(clearance, measured), clearance)
        person_clearance = np.where(running, np.minimum(person_clearance, near_person),
                                    person_clearance)
        discomfort = np.where(running & (near_person < DISCOMFORT_DISTANCE),
                              discomfort + sim.dt, discomfort)
        cycles = np.where(running, cycles + 1, cycles)
        hit = running & np.isfinite(event_t)
        stationary |= (hit & contact
                       & (np.linalg.norm(step, axis=-1) < STATIONARY_SPEED * sim.dt))
        outcome = np.where(hit & (obstacle_t <= goal_t), COLLISION,
                           np.where(hit, SUCCESS, outcome))
        moved = np.where(running[:, None], np.where(hit[:, None], event_pose, new_pose), pose)
        if safety is not None:
            safety.moved(pose, moved, sim.dt)
        pose = moved
        now = after
        if record:
            trace['position'].append(pose[:, :2].copy())
            trace['yaw'].append(pose[:, 2].copy())
            trace['command'].append(cycle.command)
            trace['attractive'].append(np.linalg.norm(cycle.rotated_attractive, axis=-1))
            trace['repulsive'].append(np.linalg.norm(cycle.repulsive, axis=-1))
            trace['alpha'].append(cycle.alpha)
            trace['obstacles'].append(now)
    outcome = np.where(outcome == RUNNING, TIMEOUT, outcome)
    return RunResult(outcome=outcome, path_length=length, cycles=cycles,
                     final_position=pose[:, :2].copy(), min_clearance=clearance,
                     trace={k: np.array(v) for k, v in trace.items()} if record else None,
                     stationary=stationary, person_clearance=person_clearance,
                     discomfort_time=discomfort,
                     safety_states=None if safety is None else safety.states)


class _SafetyLayer:
    """
    The passive-safety filter on the moving loop's commands, after :func:`_guarded`.

    As ``NavigationSession`` applies it: the true pose (exact offline, age 0), the forward
    speed from the poses (the last cycle's displacement on the heading now, over ``dt``; 0 at
    first), the obstacles' age as the latency, ``dt`` as the period, and what the planner knows
    told people from posts by :func:`ripf_nav.core.safety.passive_filter.tracked_obstacles`:
    the discs seen with their estimated velocities and, with obstacle lists, every circle of
    every wall's chain.  Batched (:mod:`ripf_nav.core.safety.filter_batched_kernel`); one trial
    (dynamics, scan) through the node's scalar kernel, bit for bit the same and about 50 times
    cheaper there.  Counts running cycles per state.
    """

    def __init__(self, world: WorldBatch, trials: int, params: PlannerParams,
                 sim: SimulationParams, lidar: bool = False) -> None:
        self.params, self.stopping = safety_params(params, lidar)   # lidar: a scan sensor
        self.robot_radius, self.period, self.trials = params.robot_radius, sim.dt, trials
        self.limits = (params.v_max, params.omega_max)
        walls = len(world.wall_radii) if len(world.walls) else 0
        self.walls = (np.broadcast_to(world.wall_centres.reshape(walls, 2), (trials, walls, 2)),
                      np.broadcast_to(world.wall_radii.reshape(walls), (trials, walls)))
        self.measured_v = np.zeros(trials)
        self.states = np.zeros((trials, len(SAFETY_STATES)), np.int64)
        self.last = None
        self.kept = np.zeros((trials, 3))          # the lane each trial leaves, bias weight
        self.scalar = SafetyFilter() if trials == 1 else None

    def __call__(self, command: np.ndarray, pose: np.ndarray, running: np.ndarray,
                 centres: np.ndarray, radii: np.ndarray, velocities: np.ndarray,
                 age, with_walls: bool = True, valid: Optional[np.ndarray] = None,
                 walked_since: Optional[np.ndarray] = None,
                 position_std: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Return the filtered ``(T, 2)`` commands.

        ``centres`` ``(T, N, 2)``, ``radii`` ``(T, N)``, ``velocities`` ``(T, N, 2)`` of the
        discs seen, ``age`` [s] (scalar or ``(T,)``) their age; ``valid`` ``(T, N)`` marks
        the real entries of padded rows (None: all); ``walked_since`` ``(T, N)`` [s] since
        each disc's track last walked (``person_memory``; None: speed alone decides);
        ``position_std`` ``(T, N)`` [m] their tracks' position sigmas (None: 0).
        """
        centres = np.asarray(centres, float).reshape(self.trials, -1, 2)
        radii = np.broadcast_to(np.asarray(radii, float), centres.shape[:2])
        velocities = np.asarray(velocities, float).reshape(centres.shape)
        position_std = np.broadcast_to(np.asarray(0.0 if position_std is None else position_std,
                                                  float), radii.shape)
        if walked_since is not None:
            walked_since = np.asarray(walked_since, float).reshape(radii.shape)
        if with_walls and self.walls[1].shape[1]:
            centres = np.concatenate([centres, self.walls[0]], axis=1)
            radii = np.concatenate([radii, self.walls[1]], axis=1)
            velocities = np.concatenate([velocities, np.zeros(self.walls[0].shape)], axis=1)
            position_std = np.concatenate([position_std, np.zeros(self.walls[1].shape)], axis=1)
            if valid is not None:
                valid = np.concatenate([valid, np.ones(self.walls[1].shape, bool)], axis=1)
            if walked_since is not None:
                walked_since = np.concatenate(
                    [walked_since, np.full(self.walls[1].shape, np.inf)], axis=1)
        obstacles = tracked_obstacles(centres, radii, velocities, position_std, self.params,
                                      walked_since)
        if self.scalar is not None:
            keep = slice(None) if valid is None else np.asarray(valid[0], bool)
            one = self.scalar(tuple(command[0]), tuple(pose[0]), self.measured_v[0],
                              float(np.reshape(age, -1)[0]), self.period,
                              Obstacles(*(np.ascontiguousarray(a[0][keep]) for a in obstacles)),
                              self.robot_radius, self.limits, self.stopping, self.params,
                              kept=tuple(self.kept[0]))
            self.last = BatchFilterResult(*(np.array([x]) for x in (
                one.v, one.omega, np.int8(SAFETY_STATES.index(one.state)), one.limited_v,
                one.leaving)))
        else:
            self.last = safety_filter_batch(command, pose, self.measured_v, age, self.period,
                                            obstacles, valid, self.robot_radius, self.limits,
                                            self.stopping, self.params, kept=self.kept)
        self.kept = self.last.leaving.reshape(self.trials, 3)
        self.states += running[:, None] & (self.last.state[:, None]
                                           == np.arange(len(SAFETY_STATES)))
        return np.column_stack([self.last.v, self.last.omega])

    def moved(self, before: np.ndarray, after: np.ndarray, dt: float) -> None:
        """Estimate the forward speed from one cycle's poses (as the node from its poses)."""
        step = after[:, :2] - before[:, :2]
        self.measured_v = (step[:, 0] * np.cos(after[:, 2])
                           + step[:, 1] * np.sin(after[:, 2])) / dt


class MarkerObserver:
    """
    The planner's view of a moving world through ``obstacles`` lists at ``OBSTACLE_RATE``.

    As the simulated robot publishes them: every ``1 / OBSTACLE_RATE`` s of simulated time a
    list of every disc where it is then, stamped then, one key per disc (``trial/index``);
    the velocities are estimated from those lists alone, as the node's session does
    (:func:`ripf_nav.core.perception.obstacle_view.track_list`, ``obstacle_tracker``), never
    read from the world.  Between lists the planner has the last list's positions: as they
    were (``static``) or moved on to the cycle's time with the estimated velocities (``predict``).
    """

    def __init__(self, world: WorldBatch, rate: float = None, tracker: str = 'difference') -> None:
        self.world = world
        self.period = 1.0 / (rate if rate is not None else OBSTACLE_RATE)
        self.tracker = tracker                     # obstacle_tracker: as the node's known ones
        self.tracks = TrackTable.empty()
        self.sigmas = np.zeros(world.trials * world.per_trial)   # of the last cycle's view
        self.keys = tuple(f'{t}/{i}' for t in range(world.trials)
                          for i in range(world.per_trial))
        self.next_list = 0.0
        self.stamp = 0.0
        self.positions = world.centres_at(0.0)

    def __call__(self, time: float, extrapolate: bool) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(T, N, 2)`` centres and velocities the planner has at ``time`` [s]."""
        shape = (self.world.trials, self.world.per_trial, 2)
        if time >= self.next_list - 1e-9:
            self.stamp = time
            self.positions = self.world.centres_at(time)
            self.tracks, _ = track_list(self.tracks, time, self.keys,
                                        self.positions.reshape(-1, 2), self.tracker)
            self.next_list += self.period
        velocities, self.sigmas = list_view(self.tracks, self.keys, time)
        velocities = velocities.reshape(shape)
        if extrapolate and time > self.stamp:
            return self.positions + velocities * (time - self.stamp), velocities
        return self.positions, velocities

    def walked_since(self, time: float) -> np.ndarray:
        """Return ``(T, N)`` [s] since each disc's track last walked (inf: never)."""
        since = time - walked_times(self.tracks, self.keys)
        return since.reshape(self.world.trials, self.world.per_trial)


def _guarded(cycle: CycleResult, pose: np.ndarray, goal: np.ndarray, centres: np.ndarray,
             radii: np.ndarray, guard_centres: np.ndarray, guard_radii: np.ndarray,
             params: PlannerParams) -> CycleResult:
    """
    Apply the node's safety layers to a batch of commands (``NavigationSession.on_pose``).

    The goal-approach limit, then the clearance guard (:mod:`ripf_nav.core.safety.guard`), which
    sees the planner's obstacles and, under ``predict``, also where they were seen: a person next
    to the robot stops it even when predicted to have walked on.
    """
    command = goal_approach_limit_batch(cycle.command, pose[:, :2], pose[:, 2], goal, params)
    if guard_centres is not centres:
        guard_centres = np.concatenate([centres, guard_centres], axis=1)
        guard_radii = np.concatenate([radii, guard_radii], axis=1)
    command, _ = clearance_guard_batch(command, pose[:, :2], pose[:, 2], guard_centres,
                                       guard_radii, params)
    return cycle._replace(command=command)

"""
The planner's command through the adaptive controller and the uncertain dynamics.

:class:`DynamicsMotion` is a ``motion(pose, cycle, sim)`` model for
:func:`ripf_nav.core.simulation.offline_loop.simulate` (one trial): each control cycle of
``sim.dt`` holds the planner's saturated u_d (17) and runs ``round(sim.dt / substep)`` 1 ms
sub-steps of controller (20)-(25) and dynamics (3)
(:func:`ripf_nav.core.control.velocity_tracking.tracking_step`).  It records the tracking error,
estimates, torques and the Lyapunov function (28) per cycle.
"""

from __future__ import annotations

from typing import Dict, List

import numpy as np
from ripf_nav.core.control.velocity_tracking import (initial_tracking_state, lyapunov_value,
                                                     tracking_step, TrackingSetup)
from ripf_nav.core.params import SimulationParams
from ripf_nav.core.planning.batched_kernel import CycleResult

#: Relative slack on the Lyapunov bound check (floating point only).
BOUND_TOLERANCE = 1e-9


class DynamicsMotion:
    """Closed loop planner -> controller -> dynamics for one robot (records as it goes)."""

    def __init__(self, start: np.ndarray, setup: TrackingSetup, substep: float = 1e-3) -> None:
        self.setup = setup
        self.substep = substep
        self.state = initial_tracking_state(setup, pose=tuple(np.asarray(start, float)[:3]))
        self.v0 = lyapunov_value(self.state, setup)
        self.records: Dict[str, List] = {k: [] for k in (
            't', 'e', 'e_abs_max', 'g_hat', 'b_hat', 'tau', 'tau_abs_max', 'V', 'V_max',
            'V_bound', 'u', 'u_d')}

    def __call__(self, pose: np.ndarray, cycle: CycleResult, sim: SimulationParams) -> np.ndarray:
        command = (float(cycle.command[0, 0]), float(cycle.command[0, 1]))
        substeps = max(1, int(round(sim.dt / self.substep)))
        self.state, diag = tracking_step(self.state, command, sim.dt, substeps, self.setup)
        b1, b2 = self.setup.uncertainty.disturbance_bounds
        rec = self.records
        rec['t'].append(self.state.time)
        rec['e'].append(diag.e)
        rec['e_abs_max'].append(diag.e_abs_max)
        rec['g_hat'].append(self.state.controller.g_hat)
        rec['b_hat'].append(self.state.controller.b_hat)
        rec['tau'].append(diag.tau)
        rec['tau_abs_max'].append(diag.tau_abs_max)
        rec['V'].append(diag.V)
        rec['V_max'].append(diag.V_max)
        rec['V_bound'].append(self.v0 + (b1 + b2) * diag.rho_integral)
        rec['u'].append(self.state.robot[3:5])
        rec['u_d'].append(diag.u_d)
        x, y, theta = self.state.robot[:3]
        return np.array([[x, y, theta]])

    def arrays(self) -> Dict[str, np.ndarray]:
        """Return the records as arrays over cycles."""
        return {k: np.array(v, float) for k, v in self.records.items()}

    def summary(self) -> Dict[str, object]:
        """Return the JSON fields of ``plan --model dynamics`` (INTERFACES.md)."""
        data = self.arrays()
        if not len(data['t']):
            return {'rms_e1': 0.0, 'rms_e2': 0.0, 'max_abs_torque_nm': 0.0,
                    'g_hat': list(self.state.controller.g_hat),
                    'b_hat': list(self.state.controller.b_hat), 'lyapunov_bound_held': True}
        held = bool(np.all(data['V_max'] <= data['V_bound'] * (1 + BOUND_TOLERANCE) + 1e-15))
        return {
            'rms_e1': float(np.sqrt(np.mean(data['e'][:, 0] ** 2))),
            'rms_e2': float(np.sqrt(np.mean(data['e'][:, 1] ** 2))),
            'max_abs_torque_nm': float(data['tau_abs_max'].max()),
            'g_hat': [float(v) for v in self.state.controller.g_hat],
            'b_hat': [float(v) for v in self.state.controller.b_hat],
            'lyapunov_bound_held': held,
        }

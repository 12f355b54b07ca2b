"""
Statistics of Monte-Carlo trials and the paper's Table 2 numbers they are compared with.

Wilson intervals for success counts, Student-t intervals over seeds, the per-method summary of
:class:`ripf_nav.core.simulation.monte_carlo.TrialResults`, and a digest that shows two runs
used the same maps.
"""

from __future__ import annotations

import hashlib
import math
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

from ripf_nav.core.simulation.monte_carlo import TrialResults
from ripf_nav.core.simulation.offline_loop import COLLISION, SUCCESS, TIMEOUT

#: Methods that are ours, not the paper's, and the mark they carry beside its numbers.
BEYOND_METHODS = ('ri-apf-plus',)
BEYOND_LABEL = 'ours, beyond the paper'

#: Table 2 of the paper (random dense map, 100 trials): successes and path length of successes.
PAPER_TABLE2: Dict[str, Dict[str, float]] = {
    'tapf': {'success': 30, 'path_length_mean_m': 149.42, 'path_length_std_m': 4.91},
    'rt-apf': {'success': 44, 'path_length_mean_m': 158.96, 'path_length_std_m': 5.92},
    'ri-apf': {'success': 91, 'path_length_mean_m': 156.24, 'path_length_std_m': 5.66},
}
#: Scenario whose trials Table 2 reports.
PAPER_SCENARIO = 'random_dense'
PAPER_TRIALS = 100


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054
                    ) -> Tuple[float, float]:
    """Wilson score interval for a binomial proportion (95 % by default)."""
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


#: Two-sided 95 % Student-t quantiles t_{0.975, df} for df = 1..30.
_T975 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
         2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
         2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423)


def t_quantile_975(df: int) -> float:
    """t_{0.975, df}: table for df <= 30, then the Cornish-Fisher expansion (error < 1e-4)."""
    if df < 1:
        raise ValueError(f'df = {df}: must be >= 1')
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return (z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2))


def t_interval(values: Sequence[float]) -> Dict[str, Optional[float]]:
    """Mean and 95 % Student-t interval over independent replicates (e.g. seeds)."""
    data = np.asarray([v for v in values if v is not None and np.isfinite(v)], float)
    if data.size == 0:
        return {'mean': None, 'ci95': None, 'n': 0}
    mean = float(data.mean())
    if data.size < 2:
        return {'mean': mean, 'ci95': None, 'n': int(data.size)}
    half = t_quantile_975(data.size - 1) * float(data.std(ddof=1)) / math.sqrt(data.size)
    return {'mean': mean, 'ci95': [mean - half, mean + half], 'n': int(data.size)}


def summarize(results: TrialResults, goal: np.ndarray, near_goal: float) -> Dict[str, Any]:
    """
    Return the counts and path-length statistics of one method's trials (successes only, ddof = 1).

    ``near_goal`` [m]: timeouts that end within this distance of the goal are counted in
    ``timeout_near_goal`` (the GNRON signature, SPEC 10.7); the rest stalled elsewhere.
    """
    outcome = results.outcome
    success = outcome == SUCCESS
    lengths = results.path_length[success]
    timeouts = outcome == TIMEOUT
    distance = np.linalg.norm(results.final_position - goal, axis=-1)
    n = int(outcome.size)
    k = int(success.sum())
    low, high = wilson_interval(k, n)
    return {
        'success': k,
        'collision': int((outcome == COLLISION).sum()),
        'timeout': int(timeouts.sum()),
        'path_length_mean_m': round(float(lengths.mean()), 6) if k else None,
        'path_length_std_m': round(float(lengths.std(ddof=1)), 6) if k > 1 else None,
        'success_rate': k / n if n else None,
        'success_wilson95': [round(low, 6), round(high, 6)],
        'cycles_mean_success': round(float(results.cycles[success].mean()), 3) if k else None,
        'timeout_near_goal': int((timeouts & (distance <= near_goal)).sum()),
    }


def paper_numbers(scenario_name: str, method: str) -> Optional[Dict[str, float]]:
    """Table 2's numbers for ``method`` on the paper's random dense map, else None."""
    if scenario_name != PAPER_SCENARIO:
        return None
    row = PAPER_TABLE2.get(method)
    return dict(row) if row is not None else None


def maps_digest(centres: np.ndarray, radii: np.ndarray) -> str:
    """SHA-256 (first 16 hex digits) of a batch of maps, to show two runs used the same maps."""
    digest = hashlib.sha256(np.ascontiguousarray(centres, float).tobytes())
    digest.update(np.ascontiguousarray(radii, float).tobytes())
    return digest.hexdigest()[:16]

"""
Potential fields of the paper: traditional and improved attraction, repulsion, rotation.

All functions are pure and broadcast over leading batch axes: a position is ``(..., 2)``,
obstacle centres are ``(..., N, 2)`` and radii ``(..., N)``.  Equation numbers refer to Li,
Song, Ji, Zhang, Mathematics 2024, 12(19), 2965, as reconstructed in SPEC.md.
"""

from __future__ import annotations

import math
from typing import Callable, Dict, Optional, Tuple

import numpy as np

#: Smallest obstacle distance used in (7); keeps the unbounded repulsion finite at rho = 0.
MIN_OBSTACLE_DISTANCE = 1e-6
#: Smallest goal distance used in (9); the command is zero inside the goal tolerance anyway.
MIN_GOAL_DISTANCE = 1e-9
#: Largest attraction scale k_att sigma(d) / d of (9); an overflowing sigma is capped to it.
MAX_ATTRACTION_SCALE = float(np.finfo(float).max / 1e6)

SigmaFunction = Callable[[np.ndarray, Tuple[float, float, float]], np.ndarray]


def _norm(vectors: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum('...i,...i->...', vectors, vectors))


# --------------------------------------------------------------------------- attraction


def traditional_attractive_potential(position: np.ndarray, goal: np.ndarray,
                                     k_att: float) -> np.ndarray:
    """U_att = 1/2 k_att d^2, eq. (4).  Returns ``(...)`` [J-like units]."""
    d = _norm(np.asarray(goal, float) - np.asarray(position, float))
    return 0.5 * k_att * d ** 2


def traditional_attractive_force(position: np.ndarray, goal: np.ndarray,
                                 k_att: float) -> np.ndarray:
    """F_att = -grad U_att = k_att (p_t - p), eq. (5).  Returns ``(..., 2)``."""
    return k_att * (np.asarray(goal, float) - np.asarray(position, float))


def sigma_fixed_map(d: np.ndarray, lam: Tuple[float, float, float]) -> np.ndarray:
    """sigma(d) = l1 d^l2 + l3 / d, the fixed-scenario sigma (Sec. 4.1, SPEC 3.2)."""
    l1, l2, l3 = lam
    return l1 * d ** l2 + l3 / d


def sigma_random_map(d: np.ndarray, lam: Tuple[float, float, float]) -> np.ndarray:
    """sigma(d) = l1 e^(-1/d) + (l2 d)^(-l3), the random-map sigma (Sec. 4.1, SPEC 3.1)."""
    l1, l2, l3 = lam
    with np.errstate(over='ignore'):
        return l1 * np.exp(-1.0 / d) + (l2 * d) ** (-l3)


def sigma_random_map_alt(d: np.ndarray, lam: Tuple[float, float, float]) -> np.ndarray:
    """sigma(d) = l1 e^(+1/d) + (l2 d)^(-l3): SPEC 3.1's other reading (violates (ii))."""
    l1, l2, l3 = lam
    with np.errstate(over='ignore'):
        return l1 * np.exp(np.minimum(1.0 / d, 700.0)) + (l2 * d) ** (-l3)


SIGMA_FUNCTIONS: Dict[str, SigmaFunction] = {
    'fixed_map': sigma_fixed_map,
    'random_map': sigma_random_map,
    'random_map_alt': sigma_random_map_alt,
}


def improved_attractive_force(position: np.ndarray, goal: np.ndarray, k_att: float,
                              sigma: SigmaFunction,
                              lam: Tuple[float, float, float]) -> np.ndarray:
    """
    F_att = k_att sigma(d) (p_t - p) / d, eq. (9); magnitude k_att sigma(d).

    Returns ``(..., 2)``; zero where d = 0 (the direction is undefined on the goal).
    """
    offset = np.asarray(goal, float) - np.asarray(position, float)
    d = _norm(offset)
    safe_d = np.maximum(d, MIN_GOAL_DISTANCE)
    with np.errstate(over='ignore', invalid='ignore'):
        scale = np.where(d > 0.0, k_att * sigma(safe_d, lam) / safe_d, 0.0)
    scale = np.nan_to_num(scale, nan=0.0, posinf=MAX_ATTRACTION_SCALE)
    return scale[..., None] * offset


def improved_attractive_potential(position: np.ndarray, goal: np.ndarray, k_att: float,
                                  sigma: SigmaFunction, lam: Tuple[float, float, float],
                                  lower_limit: float = 1.0, nodes: int = 64) -> np.ndarray:
    """
    U_att = k_att * integral from d0 to d of sigma(s) ds, eq. (8) with d0 > 0 (SPEC 10.3).

    Evaluated by Gauss-Legendre quadrature (independent of the closed-form force (9), so tests
    can differentiate it numerically).  Returns ``(...)``.
    """
    d = _norm(np.asarray(goal, float) - np.asarray(position, float))
    x, w = np.polynomial.legendre.leggauss(nodes)
    half = 0.5 * (d - lower_limit)
    s = lower_limit + half[..., None] * (x + 1.0)
    return k_att * half * np.sum(w * sigma(s, lam), axis=-1)


# --------------------------------------------------------------------------- repulsion


def obstacle_distances(position: np.ndarray, centres: np.ndarray, radii: np.ndarray,
                       distance_mode: str = 'center') -> Tuple[np.ndarray, np.ndarray]:
    """
    rho_j and grad rho_j for every obstacle.

    rho_j = |p - c_j| (centre mode) or |p - c_j| - R_j (surface mode); the gradient
    (p - c_j) / |p - c_j| points away from the obstacle in both modes and is zero at the centre.
    Returns ``(..., N)`` distances and ``(..., N, 2)`` unit gradients.
    """
    away = np.asarray(position, float)[..., None, :] - np.asarray(centres, float)
    centre_distance = _norm(away)
    with np.errstate(invalid='ignore', divide='ignore'):
        gradient = np.where(centre_distance[..., None] > 0.0,
                            away / centre_distance[..., None], 0.0)
    if distance_mode == 'surface':
        return centre_distance - np.asarray(radii, float), gradient
    return centre_distance, gradient


def repulsive_potential(rho: np.ndarray, k_rep: float, d_safe: float) -> np.ndarray:
    """U_rep = 1/2 k_rep (1/rho - 1/d*)^2 for rho <= d*, else 0, eq. (6).  Shape of ``rho``."""
    safe_rho = np.maximum(rho, MIN_OBSTACLE_DISTANCE)
    return np.where(rho <= d_safe, 0.5 * k_rep * (1.0 / safe_rho - 1.0 / d_safe) ** 2, 0.0)


def repulsive_forces(rho: np.ndarray, gradient: np.ndarray, k_rep: float,
                     d_safe: float) -> np.ndarray:
    """
    F_rep,j = (k_rep / rho^2)(1/rho - 1/d*) grad rho for rho <= d*, else 0, eq. (7).

    ``rho`` is ``(..., N)``, ``gradient`` ``(..., N, 2)``; returns ``(..., N, 2)``.  rho is
    clamped to :data:`MIN_OBSTACLE_DISTANCE`, so the force stays finite on an obstacle centre.
    """
    safe_rho = np.maximum(rho, MIN_OBSTACLE_DISTANCE)
    magnitude = np.where(rho <= d_safe,
                         k_rep / safe_rho ** 2 * (1.0 / safe_rho - 1.0 / d_safe), 0.0)
    return magnitude[..., None] * gradient


# --------------------------------------------------------------------------- rotation


def rotate(vectors: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """R(alpha) v for ``(..., 2)`` vectors and ``(...)`` angles (eq. (11) acting on the force)."""
    c, s = np.cos(alpha), np.sin(alpha)
    x, y = vectors[..., 0], vectors[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], -1)


def rotation_angle(attractive: np.ndarray, repulsive_sum: np.ndarray,
                   alpha_max: float) -> np.ndarray:
    """
    Compute the rotation angle alpha = sat(D r(beta) pi, alpha_max), eqs. (13)-(16).

    D = +1 if c > 0 else -1 with c = (F_att x sum F_rep)_z (15, SPEC's reading: rotate away from
    the obstacle); r(beta) = (1 - cos beta) / 2, or 0 when either force is zero (16).
    Returns ``(...)`` angles in [-alpha_max, alpha_max] [rad].
    """
    ax, ay = attractive[..., 0], attractive[..., 1]
    rx, ry = repulsive_sum[..., 0], repulsive_sum[..., 1]
    na = np.hypot(ax, ay)
    nr = np.hypot(rx, ry)
    active = (na > 0.0) & (nr > 0.0)
    sa = np.where(active, na, 1.0)
    sr = np.where(active, nr, 1.0)
    # normalise first: forces can be huge near an obstacle centre
    cross = (ax / sa) * (ry / sr) - (ay / sa) * (rx / sr)
    cos_beta = np.clip((ax / sa) * (rx / sr) + (ay / sa) * (ry / sr), -1.0, 1.0)
    direction = np.where(cross > 0.0, 1.0, -1.0)
    smoothing = np.where(active, 0.5 * (1.0 - cos_beta), 0.0)
    return np.clip(direction * smoothing * math.pi, -alpha_max, alpha_max)


# --------------------------------------------------------------------------- ri-apf-plus


def goal_repulsion_factor(distance: np.ndarray, reach: float, exponent: float) -> np.ndarray:
    """
    Return min(1, d / reach)^n: the goal-aware repulsion's scale of the sum (7) (ri-apf-plus).

    Ge and Cui's goal-distance factor normalised to 1 at ``reach`` (a multiple of d*): the
    repulsion vanishes at the goal, so the goal is the minimum of the field (no GNRON), and is
    the paper's (7) at ``d >= reach``.  ``distance`` ``(...)`` [m]; ``reach`` > 0 [m].
    """
    ratio = np.asarray(distance, float) / reach
    return np.minimum(np.maximum(ratio, 0.0), 1.0) ** exponent    # 1 ** n = 1


def hysteresis_direction(cross: np.ndarray, previous: np.ndarray, margin: float,
                         dwelling: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Return D of (15) with hysteresis: the last sign ``previous`` is kept while ``|c| <= margin``.

    ``dwelling`` ``(...)`` bool (ri-apf-plus rotation dwell): where True the last sign is kept
    whatever c, because it was chosen less than the dwell time ago.  ``previous`` = 0 (no last
    sign), or ``margin`` = 0 (except on an exact tie c = 0) without ``dwelling``, gives the
    paper's D = +1 if c > 0 else -1, so the rotation no longer flips every cycle on a symmetry
    line (ri-apf-plus).
    """
    direction = np.where(cross > 0.0, 1.0, -1.0)
    keep = np.abs(cross) <= margin
    if dwelling is not None:
        keep = keep | dwelling
    hold = (previous != 0.0) & keep
    return np.where(hold, previous, direction)


def free_run(away_x: np.ndarray, away_y: np.ndarray, ux: np.ndarray, uy: np.ndarray,
             reach: np.ndarray) -> np.ndarray:
    """
    Return the run along the unit vector u before p enters |p - c| < reach (safe step).

    ``away`` = p - c.  With b = away . u and q = |away|^2 - reach^2: inside or on the disc
    (q <= 0) the run is 0 when moving inwards (b < 0) and unbounded otherwise (the distance to
    c never shrinks); outside it is the first root q / (-b + sqrt(b^2 - q)) of the ray-circle
    equation when the ray enters (b < 0, b^2 > q), else unbounded.  Returns ``(...)`` [m].
    """
    b = away_x * ux + away_y * uy
    q = away_x * away_x + away_y * away_y - reach * reach
    disc = b * b - q
    with np.errstate(invalid='ignore', divide='ignore'):
        enter = q / (np.sqrt(np.maximum(disc, 0.0)) - b)
    outside = np.where((b < 0.0) & (disc > 0.0), enter, np.inf)
    return np.where(q <= 0.0, np.where(b < 0.0, 0.0, np.inf), outside)

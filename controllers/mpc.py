"""FOV-constrained linear MPC for tracking a moving landing pad, solved with OSQP directly.

This is the reference horizontal controller of the benchmark (the seed system's MPC, with the
defects listed in ``SEED_NOTES.md`` fixed). Per step it solves, for the horizontal relative
position ``x = p_drone - p_target`` (world frame, metres), the drone's horizontal velocity
``v`` and the velocity command ``u`` (m/s)::

    minimise    sum_{k=0}^{N-1}  x[k+1]' Q x[k+1] + d[k]' R d[k]
                                 + (d[k] - d[k-1])' R_diff (d[k] - d[k-1]) + W 1' s[k+1]
    subject to  v[k+1] = a v[k] + (1 - a) u[k]
                x[k+1] = x[k] + beta v[k] + (dt - beta) u[k] - S Rot(k theta) v_tag
                x[0], v[0] given, d[k] = u[k] - u_ff[k], d[-1] = u[-1] - u_ff[-1]
                -v_max <= u[k] <= v_max                 (hard, per axis)
                -b - s[k+1] <= x[k+1] <= b + s[k+1],    s[k+1] >= 0   (soft, per axis)

with ``Q = q I``, ``R = r I``, ``R_diff = r_d I`` and ``b`` the per-world-axis camera-footprint
bound from :func:`camera_footprint_bound_m`. The L1 slack keeps the QP feasible when the tag
already sits outside the bound (or the rover outruns ``v_max``) while pulling it back in.

The drone: the autopilot's closed velocity loop as a first-order lag ``tau dv/dt = u - v``
(``tau = MpcConfig.velocity_lag_s``), discretised exactly for a command held over each step:
``a = exp(-dt / tau)`` and ``beta = tau (1 - a)``, the distance that the velocity state
alone covers in one step. ``tau = 0`` is an instant velocity response (``a = beta = 0``).

The target: a coordinated turn at the rate ``omega`` (the rover's IMU yaw rate), held over
the horizon: its velocity ``Rot(omega t) v_tag`` turns at constant speed, ``theta = omega dt``
per step, and ``S = integral_0^dt Rot(omega t) dt`` (``= dt I`` for ``omega = 0``) is the
exact step of its position.

The feed-forward: ``u_ff[k] = Rot(k theta) u_bar`` with ``v_ff[k] = Rot(k theta) v_bar``, the
unique turning input and drone velocity that keep ``x`` constant, from

    Rot(theta) v_bar = a v_bar + (1 - a) u_bar,     beta v_bar + (dt - beta) u_bar = S v_tag

(:func:`steady_turn_feedforward`). The effort and rate terms penalise the deviation
``d`` from it, not from ``v_tag``: with ``e = v - v_ff`` the error dynamics
``x[k+1] = x[k] + beta e[k] + (dt - beta) d[k]``, ``e[k+1] = a e[k] + (1 - a) d[k]`` are
time-invariant whatever ``v_tag`` and ``omega`` are, so a pad on a circle is tracked with no
steady offset up to the speed bound, and the unconstrained solution is the feed-forward plus
a fixed linear feedback of ``(x, e, d[-1])``. With ``tau = 0`` and ``omega = 0`` all of this
is the seed's model, ``x[k+1] = x[k] + dt (u[k] - v_tag)`` with costs on ``u - v_tag``.

QP layout (condensed): the states are eliminated, ``x[k+1] = c[k] + sum_{j<=k} G[k-j] u[j]``
with ``G[m] = dt - beta a^m`` and the free response
``c[k] = x[0] + beta (1 - a^(k+1)) / (1 - a) v[0] - sum_{m<=k} S Rot(m theta) v_tag``, and
the decision vector is ``z = [u(0..N-1), s(1..N)]``, each block stored step-major as
``(N, 2)`` (index ``2 k + axis``). Against the sparse form with the states as variables and
the dynamics as equality rows, this halves the warm-started ADMM iterations on a tracking
run (a change of ``x[0]`` no longer has to travel down a chain of equality rows), which
outweighs its denser factor at N = 20. ``P`` and ``A`` depend on ``tau`` only and are built
once; :meth:`FovMpc.solve` only rewrites the vectors ``q`` (depends on ``c`` and ``u_ff``)
and ``l``/``u`` (depend on ``c`` and ``b``), then solves warm-started from the previous
solution.

The hard input bound is also enforced on the output by clipping: ADMM meets constraints only
to its tolerance, and ``|command| <= max_speed_mps`` is a guarantee callers may rely on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse

from uav_land_env.validation import (
    check_int_range,
    check_non_negative,
    check_positive,
    check_range,
)

AXES = 2
"""Horizontal world axes (x east, y north); the two axes share the weights and the bound."""

_ACCEPTED_STATUSES = frozenset(
    {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}
)
"""OSQP statuses whose iterate is used. ``solved inaccurate`` (the iteration cap was hit at an
iterate that meets OSQP's relaxed tolerances) is still far more precise than a velocity
command needs; anything else (infeasible, iteration cap, time limit, ...) falls back."""

_POLISH_SUCCESS = 1
"""OSQP's ``info.status_polish`` when polishing found the active set."""
_REFINE_FACTOR = 0.01
"""Tolerance factor of the re-solve after a failed polish (see :meth:`FovMpc._refine`)."""


#: The time constant of the simulated autopilot's closed velocity loop (s), identified by
#: the step test described at :attr:`MpcConfig.velocity_lag_s`.
IDENTIFIED_VELOCITY_LAG_S = 0.36


@dataclass(frozen=True)
class MpcConfig:
    """Weights, horizon, speed limit and OSQP settings of :class:`FovMpc`.

    The weights and the horizon are the seed system's. ``max_speed_mps`` is not: the seed
    used 1.0 m/s, which caps the rover speed it can ever land on at 1 m/s. The default
    10 m/s lets the drone keep up with an 8 m/s rover and still close a gap at 2 m/s.

    The OSQP settings were tuned with ``benchmarks/mpc_speed.py``. ADMM alone at these
    tolerances is only good to about 1e-2 m/s here (the dual tolerance scales with the
    slack weight), so polishing is on: it solves the KKT system of the identified active set
    and makes the first command match an interior-point solution to about 1e-8 m/s, for
    about 25 us. When polishing fails (about 1 % of cold, random problems) the step is
    re-solved at 100x tighter tolerances; see :meth:`FovMpc._refine`.
    """

    horizon_steps: int = 20
    """Prediction horizon N (steps); at most 500, as the condensed QP is dense in N."""
    dt_s: float = 0.05
    """Prediction step (s); the seed ran the MPC at 20 Hz with this step."""
    position_weight: float = 14.0
    """Q = position_weight * I on x[k+1] (1/m^2 units of the cost)."""
    effort_weight: float = 8.0
    """R = effort_weight * I on u[k] - v_tag, the velocity relative to the target."""
    rate_weight: float = 4.0
    """R_diff = rate_weight * I on u[k] - u[k-1]."""
    slack_weight: float = 1000.0
    """W, the L1 penalty per metre of footprint-bound violation per step and axis."""
    max_speed_mps: float = 10.0
    """Hard per-axis bound on the horizontal velocity command."""
    velocity_lag_s: float = 0.0
    """tau, the time constant of the drone's velocity response to a command; 0 (the
    default) makes the response instant, the seed's model. At most 5 s.
    :data:`IDENTIFIED_VELOCITY_LAG_S` is the simulated autopilot's, which the reference
    policy's pad-motion model uses (``ReferencePolicyConfig.with_pad_motion_model()``).

    Identified on the simulated PX4-like autopilot (``uav_land_env/sim/autopilot.py``) by
    a closed-loop step test through the environment: hovering at 5 m with no wind, the
    drone is commanded a 1 m/s horizontal velocity step at the 20 Hz control rate, and
    ``tau`` is the least-squares fit of ``1 - exp(-t / tau)`` to the normalised velocity
    over the 3 s after the step (``tests/controllers/test_velocity_lag.py`` repeats the
    test). 1 m/s keeps the response linear: larger steps saturate the 45 deg tilt limit
    and fit slower. The true response is not first order (a PI velocity loop behind the
    attitude loop: an S-shaped start and a few per cent of overshoot). What decides the
    offset on a curve is the phase lag to a command that turns at the rover's yaw rate;
    on the fast curves (0.3-0.5 rad/s), where the offset is largest, it is that of a lag of
    about this time constant. On slower curves the autopilot's integrator lags less, and
    the feed-forward leads a little too much (the drone settles slightly inside the turn).
    """
    eps_abs: float = 1e-4
    """OSQP absolute tolerance."""
    eps_rel: float = 1e-4
    """OSQP relative tolerance."""
    max_iter: int = 4000
    """OSQP iteration cap; reaching it is a failed solve (fallback)."""
    polishing: bool = True
    """Run OSQP's solution polishing (active-set refinement) after ADMM."""
    check_termination_every: int = 5
    """OSQP checks convergence every this many iterations (warm starts converge in about 10)."""
    polish_refine_iterations: int = 1
    """Iterative-refinement steps of the polished solution; 1 already reaches ~1e-8 m/s."""
    adaptive_rho_interval: int = 15
    """ADMM iterations between OSQP's step-size (rho) adaptations. OSQP's default, 50, is
    more than a warm-started step needs (about 10), so rho never adapted to the steady
    tracking problem and the median solve took 50 % more iterations."""

    def __post_init__(self) -> None:
        check_int_range("horizon_steps", self.horizon_steps, 1, 500)
        check_positive("dt_s", self.dt_s)
        check_positive("position_weight", self.position_weight)
        check_non_negative("effort_weight", self.effort_weight)
        check_non_negative("rate_weight", self.rate_weight)
        check_positive("slack_weight", self.slack_weight)
        check_positive("max_speed_mps", self.max_speed_mps)
        check_range("velocity_lag_s", self.velocity_lag_s, 0.0, 5.0)
        check_range("eps_abs", self.eps_abs, 0.0, 1.0)
        check_range("eps_rel", self.eps_rel, 0.0, 1.0)
        if self.eps_abs == 0.0 and self.eps_rel == 0.0:
            raise ValueError("eps_abs and eps_rel cannot both be 0; set one of them > 0, e.g. 1e-4")
        check_int_range("max_iter", self.max_iter, 1, None)
        if not isinstance(self.polishing, bool):
            raise TypeError(f"polishing must be a bool, got {self.polishing!r}")
        check_int_range("check_termination_every", self.check_termination_every, 1, None)
        check_int_range("polish_refine_iterations", self.polish_refine_iterations, 0, 100)
        check_int_range("adaptive_rho_interval", self.adaptive_rho_interval, 1, None)

    def osqp_settings(self) -> dict[str, object]:
        """Keyword settings for ``osqp.OSQP.setup``."""
        return {
            "verbose": False,
            "warm_starting": True,
            "eps_abs": self.eps_abs,
            "eps_rel": self.eps_rel,
            "max_iter": self.max_iter,
            "polishing": self.polishing,
            "check_termination": self.check_termination_every,
            "polish_refine_iter": self.polish_refine_iterations,
            "adaptive_rho_interval": self.adaptive_rho_interval,
        }


@dataclass(frozen=True)
class MpcSolution:
    """One MPC step's result. Arrays are read-only.

    ``planned_commands_mps`` and ``predicted_relative_positions_m`` are consistent: the
    prediction is the exact roll-out of the (clipped) plan through the model of the module
    docstring, to rounding. On a fallback the plan holds the fallback command over the
    whole horizon.
    """

    command_mps: np.ndarray
    """Horizontal velocity command to apply now, shape (2,), ``|.| <= max_speed_mps``."""
    planned_commands_mps: np.ndarray
    """The whole input plan u[0..N-1], shape (N, 2); row 0 is ``command_mps``."""
    predicted_relative_positions_m: np.ndarray
    """Predicted p_drone - p_target x[0..N], shape (N+1, 2); row 0 is the measured x[0]."""
    status: str
    """OSQP's status string (e.g. ``"solved"``), or why the solve was rejected."""
    solve_time_s: float
    """Wall time of the whole :meth:`FovMpc.solve` call (validation, update, OSQP, roll-out)."""
    used_fallback: bool
    """True when the solver result was rejected and the fallback command was returned."""
    max_slack_m: float
    """Largest footprint-bound violation along the prediction (m); 0 when the bound holds."""
    solver_iterations: int = 0
    """ADMM iterations OSQP used (diagnostic)."""
    feedforward_mps: np.ndarray | None = None
    """u_ff[0], shape (2,): the command that holds the current offset on the predicted
    target motion; ``command_mps - feedforward_mps`` is the MPC's correction."""


def vertical_fov_rad(hfov_rad: float, image_width_px: int, image_height_px: int) -> float:
    """Vertical field of view of a pinhole camera with square pixels.

    ``vfov = 2 atan(tan(hfov / 2) * height / width)``; for the default 1.74 rad, 640x480
    camera this is about 1.45 rad.
    """
    check_range("hfov_rad", hfov_rad, 0.0, math.pi, low_inclusive=False, high_inclusive=False)
    check_int_range("image_width_px", image_width_px, 1, None)
    check_int_range("image_height_px", image_height_px, 1, None)
    return 2.0 * math.atan(math.tan(0.5 * hfov_rad) * image_height_px / image_width_px)


def camera_footprint_bound_m(
    height_above_pad_m: float,
    hfov_rad: float,
    vfov_rad: float,
    yaw_rad: float,
    margin_m: float = 0.25,
    fraction: float = 0.8,
    minimum_bound_m: float = 0.05,
) -> np.ndarray:
    """Per-world-axis bound ``b`` on ``|p_drone - p_target|`` that keeps the tag in view.

    The downward camera sees, on the pad plane ``height_above_pad_m`` below it (camera
    height, i.e. the body height minus the 0.10 m camera offset, minus the pad top), a
    rectangle centred under the camera with half extents ``h tan(vfov / 2)`` along the body
    x (forward) axis and ``h tan(hfov / 2)`` along the body y (left) axis: the image width
    spans body y, as for a camera pitched down from looking forward. The body is yawed by
    ``yaw_rad`` (ENU, from world x, counter-clockwise). The result is the largest-area
    world-axis-aligned box inscribed in that rotated rectangle, scaled by ``fraction`` (lens
    edges, attitude tilt), minus ``margin_m`` (the tag's own half size: 0.25 m is half the
    printed 0.40 m tag with its border), floored at ``minimum_bound_m`` so that the MPC's
    soft box never collapses.

    Returns a new array ``[b_x, b_y]`` in metres.
    """
    height = check_non_negative("height_above_pad_m", height_above_pad_m)
    hfov = check_range(
        "hfov_rad", hfov_rad, 0.0, math.pi, low_inclusive=False, high_inclusive=False
    )
    vfov = check_range(
        "vfov_rad", vfov_rad, 0.0, math.pi, low_inclusive=False, high_inclusive=False
    )
    yaw = check_range("yaw_rad", yaw_rad)
    margin = check_non_negative("margin_m", margin_m)
    scale = check_range("fraction", fraction, 0.0, 1.0, low_inclusive=False)
    floor = check_positive("minimum_bound_m", minimum_bound_m)

    half_forward_m = height * math.tan(0.5 * vfov)
    half_left_m = height * math.tan(0.5 * hfov)
    box_x_m, box_y_m = _largest_inscribed_box(half_forward_m, half_left_m, yaw)
    bound = np.array([box_x_m, box_y_m]) * scale - margin
    return np.maximum(bound, floor)


def _largest_inscribed_box(
    half_forward_m: float, half_left_m: float, yaw_rad: float
) -> tuple[float, float]:
    """Half extents of the largest-area world-axis-aligned box inside a yawed rectangle.

    The box corners (+-bx, +-by) lie in the rectangle iff their projections on the body axes
    stay within the half extents: ``bx |c| + by |s| <= a`` (forward) and
    ``bx |s| + by |c| <= d`` (left). Maximising ``bx by`` (log-concave) over that polygon
    puts the optimum either at the midpoint of one constraint's segment, where only that
    constraint is active, or at the intersection of both.
    """
    c, s = abs(math.cos(yaw_rad)), abs(math.sin(yaw_rad))
    a, d = half_forward_m, half_left_m
    if a <= 0.0 or d <= 0.0:
        return 0.0, 0.0
    tolerance = 1e-12 * max(a, d)

    def fits(bx: float, by: float) -> bool:
        return bx * c + by * s <= a + tolerance and bx * s + by * c <= d + tolerance

    candidates = []
    if c > 0.0 and s > 0.0:
        candidates += [(a / (2.0 * c), a / (2.0 * s)), (d / (2.0 * s), d / (2.0 * c))]
    determinant = c * c - s * s
    if abs(determinant) > 1e-12:
        candidates.append(((a * c - d * s) / determinant, (d * c - a * s) / determinant))
    feasible = [(bx, by) for bx, by in candidates if bx >= 0.0 and by >= 0.0 and fits(bx, by)]
    if not feasible:  # only through rounding, at 45 deg with a == d: the square then fits
        side = min(a, d) / (c + s)
        feasible.append((side, side))
    return max(feasible, key=lambda box: box[0] * box[1])


def lag_coefficients(dt_s: float, velocity_lag_s: float) -> tuple[float, float]:
    """``(a, beta)`` of the first-order velocity lag over one step of ``dt_s``.

    ``v[k+1] = a v[k] + (1 - a) u[k]`` and ``p[k+1] = p[k] + beta v[k] + (dt - beta) u[k]``
    are the exact solution of ``tau dv/dt = u - v``, ``dp/dt = v`` for ``u`` held over the
    step: ``a = exp(-dt / tau)``, ``beta = tau (1 - a)``; ``(0, 0)`` for ``tau = 0``.
    """
    dt = check_positive("dt_s", dt_s)
    tau = check_non_negative("velocity_lag_s", velocity_lag_s)
    if tau == 0.0:
        return 0.0, 0.0
    a = math.exp(-dt / tau)
    return a, tau * (1.0 - a)


MAX_TURN_PER_STEP_RAD = math.pi / 4.0
"""The target yaw rate is clipped to this turn per prediction step (15.7 rad/s at 20 Hz, far
beyond any rover): toward half a turn per step the sampled feed-forward becomes singular."""


def _turn_step(yaw_rate_radps: float, dt_s: float) -> tuple[complex, complex, float]:
    """``(Rot(theta), S, theta)``, complex numbers where ``x + i y`` turns counter-clockwise.

    ``S = integral_0^dt exp(i omega t) dt = dt exp(i theta / 2) sinc(theta / 2)``, written
    without the division by ``omega`` that makes the usual form singular at 0.
    """
    limit = MAX_TURN_PER_STEP_RAD / dt_s
    theta = max(-limit, min(limit, yaw_rate_radps)) * dt_s
    half = 0.5 * theta
    sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
    return (
        complex(math.cos(theta), math.sin(theta)),
        dt_s * sinc * complex(math.cos(half), math.sin(half)),
        theta,
    )


def _steady_turn_complex(
    velocity: complex, rotation: complex, sweep: complex, a: float, beta: float, dt_s: float
) -> tuple[complex, complex]:
    """``(u_bar, v_bar)`` of the module docstring, in complex form (see the public wrapper)."""
    # Rot v_bar = a v_bar + (1 - a) u_bar  gives  u_bar = (Rot - a) / (1 - a) v_bar, and the
    # position equation then fixes v_bar. The divisor is dt for theta = 0 and has the
    # imaginary part (dt - beta) sin(theta) / (1 - a) otherwise, nonzero for the clipped
    # turns (|theta| <= pi / 4): it never vanishes.
    lead = (rotation - a) / (1.0 - a)
    v_bar = sweep * velocity / (beta + (dt_s - beta) * lead)
    return lead * v_bar, v_bar


def steady_turn_feedforward(
    target_velocity_mps: np.ndarray,
    target_yaw_rate_radps: float,
    dt_s: float,
    velocity_lag_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(u_bar, v_bar)``: the command and drone velocity that hold a target turning steadily.

    With the command ``Rot(k theta) u_bar`` over step ``k`` the lagged drone, starting at the
    velocity ``v_bar``, moves exactly as the target that starts at ``target_velocity_mps``
    and turns at ``target_yaw_rate_radps`` (see the module docstring), so their offset stays
    constant. ``u_bar`` is nearly the continuous-time ``v + tau dv/dt``: it leads the target
    velocity by about ``atan(tau omega) + theta / 2`` (the command must turn before the
    drone does, and it is held over a step) and is longer by about ``hypot(1, tau omega)``.
    For ``omega = 0`` both equal the target velocity.
    """
    velocity = _vector2("target_velocity_mps", target_velocity_mps)
    yaw_rate = check_range("target_yaw_rate_radps", target_yaw_rate_radps)
    a, beta = lag_coefficients(dt_s, velocity_lag_s)
    rotation, sweep, _ = _turn_step(yaw_rate, dt_s)
    u_bar, v_bar = _steady_turn_complex(
        complex(velocity[0], velocity[1]), rotation, sweep, a, beta, dt_s
    )
    return np.array([u_bar.real, u_bar.imag]), np.array([v_bar.real, v_bar.imag])


class FovMpc:
    """The reference FOV-constrained MPC; one instance per drone (it keeps warm-start state).

    Failure handling: every solve's OSQP status is checked. If it is not ``solved`` or
    ``solved inaccurate``, or the iterate is not finite, the step falls back to the previous
    command clipped to ``+-max_speed_mps`` (the seed's behaviour). Holding the last command
    is continuous (no velocity jump, so no attitude spike under the tag) and it was computed
    for a state one step away; the alternative, the target-velocity feed-forward, would
    stop closing the gap and jumps whenever the velocity estimate is noisy. Each fallback
    increments :attr:`fallback_count` and re-seeds the warm start from the last good solution
    so that one bad iterate does not poison the next solve.

    Example::

        mpc = FovMpc(MpcConfig())
        bound = camera_footprint_bound_m(4.0, 1.74, vertical_fov_rad(1.74, 640, 480), 0.0)
        step = mpc.solve(np.array([1.0, -0.5]), np.array([0.5, 0.0]), np.zeros(2), bound,
                         drone_velocity_mps=np.zeros(2), target_yaw_rate_radps=0.1)
        drone.set_velocity(step.command_mps)
    """

    def __init__(self, config: MpcConfig | None = None) -> None:
        self.config = MpcConfig() if config is None else config
        if not isinstance(self.config, MpcConfig):
            raise TypeError(f"config must be an MpcConfig, got {type(self.config).__name__}")
        self.fallback_count = 0
        """Number of solves that returned the fallback command since construction."""
        self._build()

    # -- construction -------------------------------------------------------------------
    def _build(self) -> None:
        cfg = self.config
        n, dt = cfg.horizon_steps, cfg.dt_s
        a, beta = self._a, self._beta = lag_coefficients(dt, cfg.velocity_lag_s)
        block = n * AXES  # size of the u and s blocks and of each row block
        self._u_cols = slice(0, block)
        self._s_cols = slice(block, 2 * block)
        self._input_rows = slice(0, block)  # -v_max <= u <= v_max
        self._soft_upper_rows = slice(block, 2 * block)  # x - s <= b
        self._soft_lower_rows = slice(2 * block, 3 * block)  # x + s >= -b
        self._slack_rows = slice(3 * block, 4 * block)  # s >= 0

        eye_axes = np.eye(AXES)
        eye_block = sparse.identity(block, format="csc")
        zeros = sparse.csc_matrix((block, block))
        # Condensed prediction x[k+1] = c[k] + sum_{j<=k} G[k-j] u[j], G[m] = dt - beta a^m:
        # "response" is that lower-triangular Toeplitz map per axis (dt * ones for tau = 0).
        powers = a ** np.arange(n, dtype=float)  # a^0 = 1, also for a = 0
        lags = np.subtract.outer(np.arange(n), np.arange(n))
        response = np.where(lags >= 0, dt - beta * powers[np.clip(lags, 0, None)], 0.0)
        response_axes = np.kron(response, eye_axes)
        # sum_k (d_k - d_{k-1})^2 with d_{-1} fixed: D'D, D the first-difference matrix.
        first_difference = np.eye(n) - np.eye(n, k=-1)
        difference_gram = first_difference.T @ first_difference
        input_hessian = (
            cfg.position_weight * response_axes.T @ response_axes
            + cfg.effort_weight * np.eye(block)
            + cfg.rate_weight * np.kron(difference_gram, eye_axes)
        )
        # OSQP minimises 1/2 z'Pz + q'z, hence the factors 2.
        hessian = sparse.block_diag([sparse.csc_matrix(2.0 * input_hessian), zeros], format="csc")

        # The soft-box and slack rows are scaled by W / 30: their multipliers are bounded by
        # W = 1000, far above the others, and unscaled ADMM needed about 5x more iterations
        # (p99); OSQP's Ruiz equilibration balances the matrix, not the multipliers.
        soft = self._soft_row_scale = cfg.slack_weight / 30.0
        soft_prediction = sparse.csc_matrix(soft * response_axes)
        soft_eye = soft * eye_block
        constraints = sparse.vstack(
            [
                sparse.hstack([eye_block, zeros]),
                sparse.hstack([soft_prediction, -soft_eye]),
                sparse.hstack([soft_prediction, soft_eye]),
                sparse.hstack([zeros, soft_eye]),
            ],
            format="csc",
        )

        # q, l, u and the free response c are linear in the step's data, stacked as rows
        # of 2-vectors: x0, v0, b, d[-1], then the tag's cumulative displacement T[0..N-1]
        # (T[k] = sum_{m<=k} S Rot(m theta) v_tag) and the feed-forward u_ff[0..N-1]. One
        # matrix product per vector then rewrites it (in place, no allocation).
        x0_row, v0_row, bound_row, rate_row = 0, 1, 2, 3
        tag_rows, feedforward_rows = slice(4, 4 + n), slice(4 + n, 4 + 2 * n)
        self._stack = np.zeros((4 + 2 * n, AXES))
        self._stack_x0, self._stack_v0 = self._stack[x0_row], self._stack[v0_row]
        self._stack_bound, self._stack_rate = self._stack[bound_row], self._stack[rate_row]
        # The (N, 2) blocks seen as N complex numbers x + i y, where turning is a product.
        self._stack_tag = self._stack[tag_rows].view(np.complex128).reshape(n)
        self._stack_feedforward = self._stack[feedforward_rows].view(np.complex128).reshape(n)
        ones = np.ones(n)
        # c[k] = x0 + beta (1 + a + ... + a^k) v0 - T[k]
        self._data_to_free = np.zeros((n, self._stack.shape[0]))
        self._data_to_free[:, x0_row] = ones
        self._data_to_free[:, v0_row] = beta * np.cumsum(powers)
        self._data_to_free[:, tag_rows] = -np.eye(n)
        # q_u = 2 Q G' c - 2 (R + R_diff D'D) u_ff - 2 R_diff d[-1] e_0
        self._data_to_q = 2.0 * cfg.position_weight * response.T @ self._data_to_free
        self._data_to_q[:, feedforward_rows] = -2.0 * (
            cfg.effort_weight * np.eye(n) + cfg.rate_weight * difference_gram
        )
        self._data_to_q[0, rate_row] = -2.0 * cfg.rate_weight
        # soft (G u - s) <= soft (b - c);  soft (G u + s) >= -soft (b + c)
        self._data_to_soft_upper = -soft * self._data_to_free
        self._data_to_soft_upper[:, bound_row] = soft * ones
        self._data_to_soft_lower = -soft * self._data_to_free
        self._data_to_soft_lower[:, bound_row] = -soft * ones
        self._response = response
        self._free = np.empty((n, AXES))
        self._turn_exponents = 1j * np.arange(n, dtype=float)
        self._turns = np.empty(n, dtype=np.complex128)
        self._plan_shape = (n, AXES)
        self._path_shape = (n + 1, AXES)

        self._q = np.zeros(2 * block)
        self._q[self._s_cols] = cfg.slack_weight
        self._lower = np.empty(4 * block)
        self._upper = np.empty(4 * block)
        self._lower[self._input_rows] = -cfg.max_speed_mps
        self._upper[self._input_rows] = cfg.max_speed_mps
        self._lower[self._soft_upper_rows] = -np.inf
        self._upper[self._soft_lower_rows] = np.inf
        self._lower[self._slack_rows] = 0.0
        self._upper[self._slack_rows] = np.inf
        # (N, 2) views of the entries that change every step.
        self._q_input = self._q[self._u_cols].reshape(n, AXES)
        self._upper_soft = self._upper[self._soft_upper_rows].reshape(n, AXES)
        self._lower_soft = self._lower[self._soft_lower_rows].reshape(n, AXES)
        self._hessian_upper = sparse.triu(hessian, format="csc")
        self._constraints = constraints
        self._max_speed = cfg.max_speed_mps
        self.reset()

    def reset(self) -> None:
        """Forget the warm start and OSQP's adapted step size: a new episode.

        A solver carried over from the previous episode starts from its last solution and
        rho, so an episode's commands would depend on the one flown before it (the same
        seed gave a crash after one episode and a landing in a fresh process).
        """
        # A neutral problem (everything 0, b = 1) makes the setup data valid.
        self._fill_vectors(np.zeros(AXES), np.zeros(AXES), np.zeros(AXES), np.ones(AXES),
                           np.zeros(AXES), 0.0)
        self._solver = osqp.OSQP()
        self._solver.setup(
            self._hessian_upper,
            self._q,
            self._constraints,
            self._lower,
            self._upper,
            **self.config.osqp_settings(),
        )
        self._last_good_primal: np.ndarray | None = None
        self._last_good_dual: np.ndarray | None = None

    def _fill_vectors(
        self,
        x0: np.ndarray,
        v_tag: np.ndarray,
        u_prev: np.ndarray,
        bound: np.ndarray,
        v0: np.ndarray,
        yaw_rate: float,
    ) -> np.ndarray:
        """Write the step's data into ``q``, ``l``, ``u`` in place; return ``u_ff[0]``.

        Leaves the free response ``c`` in ``self._free`` for the roll-out of the plan.
        """
        dt = self.config.dt_s
        rotation, sweep, theta = _turn_step(yaw_rate, dt)
        velocity = complex(v_tag[0], v_tag[1])
        u_bar, _ = _steady_turn_complex(velocity, rotation, sweep, self._a, self._beta, dt)
        turns = self._turns  # Rot(k theta), k = 0..N-1
        np.multiply(self._turn_exponents, theta, out=turns)
        np.exp(turns, out=turns)
        np.multiply(turns, u_bar, out=self._stack_feedforward)
        np.cumsum(turns, out=self._stack_tag)
        self._stack_tag *= sweep * velocity
        previous = u_bar / rotation  # u_ff[-1] = Rot(-theta) u_bar
        self._stack_x0[:] = x0
        self._stack_v0[:] = v0
        self._stack_bound[:] = bound
        self._stack_rate[0] = u_prev[0] - previous.real
        self._stack_rate[1] = u_prev[1] - previous.imag
        np.dot(self._data_to_q, self._stack, out=self._q_input)
        np.dot(self._data_to_soft_upper, self._stack, out=self._upper_soft)
        np.dot(self._data_to_soft_lower, self._stack, out=self._lower_soft)
        np.dot(self._data_to_free, self._stack, out=self._free)
        return self._stack[4 + self.config.horizon_steps]  # u_ff[0], copied by the caller

    # -- per step -----------------------------------------------------------------------
    def solve(
        self,
        relative_position_m: np.ndarray,
        target_velocity_mps: np.ndarray,
        last_command_mps: np.ndarray,
        footprint_bound_m: np.ndarray,
        drone_velocity_mps: np.ndarray | None = None,
        target_yaw_rate_radps: float = 0.0,
    ) -> MpcSolution:
        """Solve one MPC step and return the command to apply now.

        Args:
            relative_position_m: x[0] = p_drone - p_target, horizontal world frame, shape (2,).
            target_velocity_mps: v_tag, the target's horizontal velocity now, shape (2,).
            last_command_mps: u[-1], the command applied on the previous step, shape (2,).
            footprint_bound_m: b > 0 per world axis, e.g. from :func:`camera_footprint_bound_m`.
            drone_velocity_mps: v[0], the drone's horizontal velocity, shape (2,); ``None``
                takes ``last_command_mps``, the velocity the lag settles to under it
                (irrelevant for ``velocity_lag_s = 0``).
            target_yaw_rate_radps: omega, the target's turn rate (counter-clockwise
                positive), held over the horizon; 0 predicts a straight line. Clipped to
                :data:`MAX_TURN_PER_STEP_RAD` per step.
        """
        start = time.perf_counter()
        x0 = _vector2("relative_position_m", relative_position_m)
        v_tag = _vector2("target_velocity_mps", target_velocity_mps)
        u_prev = _vector2("last_command_mps", last_command_mps)
        bound = _vector2("footprint_bound_m", footprint_bound_m)
        if not (bound[0] > 0.0 and bound[1] > 0.0):
            raise ValueError(f"footprint_bound_m must be > 0 on both axes, got {bound.tolist()}")
        v0 = u_prev if drone_velocity_mps is None else _vector2(
            "drone_velocity_mps", drone_velocity_mps
        )
        try:
            yaw_rate = float(target_yaw_rate_radps)
        except (TypeError, ValueError):
            yaw_rate = math.nan
        if not math.isfinite(yaw_rate):
            raise ValueError(
                f"target_yaw_rate_radps must be a finite number, got {target_yaw_rate_radps!r}"
            )

        feedforward = self._fill_vectors(x0, v_tag, u_prev, bound, v0, yaw_rate)
        self._solver.update(q=self._q, l=self._lower, u=self._upper)
        result = self._solver.solve(raise_error=False)
        info = result.info
        solved = info.status_val in _ACCEPTED_STATUSES
        if solved and self.config.polishing and info.status_polish != _POLISH_SUCCESS:
            result = self._refine()
            info = result.info
            solved = info.status_val in _ACCEPTED_STATUSES
        # result.x is a fresh copy per solve: keeping it for a later re-seed costs nothing.
        plan = result.x[self._u_cols].reshape(self._plan_shape)
        if solved and np.isfinite(plan).all():
            status, used_fallback = info.status, False
            self._last_good_primal, self._last_good_dual = result.x, result.y
            plan = np.minimum(np.maximum(plan, -self._max_speed), self._max_speed)
        else:
            status = info.status if not solved else "non-finite solution"
            used_fallback = True
            self.fallback_count += 1
            self._reseed_warm_start()
            plan = np.empty(self._plan_shape)
            plan[:] = np.minimum(np.maximum(u_prev, -self._max_speed), self._max_speed)

        # The prediction is the roll-out of the returned (clipped) plan through the model.
        predicted = np.empty(self._path_shape)
        predicted[0] = x0
        np.dot(self._response, plan, out=predicted[1:])
        predicted[1:] += self._free
        max_slack_m = float((np.abs(predicted[1:]) - bound).max())
        plan.flags.writeable = False
        predicted.flags.writeable = False
        feedforward = feedforward.copy()
        feedforward.flags.writeable = False
        return MpcSolution(
            command_mps=plan[0],
            planned_commands_mps=plan,
            predicted_relative_positions_m=predicted,
            status=status,
            solve_time_s=time.perf_counter() - start,
            used_fallback=used_fallback,
            max_slack_m=max_slack_m if max_slack_m > 0.0 else 0.0,
            solver_iterations=int(info.iter),
            feedforward_mps=feedforward,
        )

    def _refine(self) -> object:
        """Continue ADMM from the current iterate at tighter tolerances, then polish again.

        Polishing guesses the active set from the ADMM iterate; in about 1 % of cold,
        random cases it fails, and the ADMM iterate alone is then only as good as the dual
        tolerance, which ``eps_rel`` times the slack weight makes loose (0.1 at the defaults,
        up to 0.07 m/s error on the first command). Tightening for these few solves keeps
        the common case fast and every answer accurate.
        """
        cfg = self.config
        self._solver.update_settings(
            eps_abs=cfg.eps_abs * _REFINE_FACTOR, eps_rel=cfg.eps_rel * _REFINE_FACTOR
        )
        try:
            return self._solver.solve(raise_error=False)
        finally:
            self._solver.update_settings(eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel)

    def _reseed_warm_start(self) -> None:
        if self._last_good_primal is None:
            self._solver.warm_start(x=np.zeros_like(self._q), y=np.zeros_like(self._lower))
        else:
            self._solver.warm_start(x=self._last_good_primal, y=self._last_good_dual)


def _vector2(name: str, value: np.ndarray) -> np.ndarray:
    """``value`` as a finite float array of shape (2,), or a ValueError naming ``name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"{name} must be a length-2 array of finite numbers, got {value!r}"
        ) from error
    if array.shape != (AXES,):
        raise ValueError(f"{name} must have shape (2,), got shape {array.shape}")
    if not (math.isfinite(array[0]) and math.isfinite(array[1])):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array

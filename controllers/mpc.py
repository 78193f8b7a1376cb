"""FOV-constrained linear MPC for tracking a moving landing pad, solved with OSQP directly.

This is the reference horizontal controller of the benchmark (the seed system's MPC, with the
defects listed in ``SEED_NOTES.md`` fixed). Per step it solves, for the horizontal relative
position ``x = p_drone - p_target`` (world frame, metres) and the drone's horizontal velocity
command ``u`` (m/s), with the target velocity ``v_tag`` held constant over the horizon::

    minimise    sum_{k=0}^{N-1}  x[k+1]' Q x[k+1] + (u[k] - v_tag)' R (u[k] - v_tag)
                                 + (u[k] - u[k-1])' R_diff (u[k] - u[k-1]) + W 1' s[k+1]
    subject to  x[k+1] = x[k] + dt (u[k] - v_tag),     x[0] given, u[-1] = last command
                -v_max <= u[k] <= v_max                 (hard, per axis)
                -b - s[k+1] <= x[k+1] <= b + s[k+1],    s[k+1] >= 0   (soft, per axis)

with ``Q = q I``, ``R = r I``, ``R_diff = r_d I`` and ``b`` the per-world-axis camera-footprint
bound from :func:`camera_footprint_bound_m`. The L1 slack keeps the QP feasible when the tag
already sits outside the bound (or the rover outruns ``v_max``) while pulling it back in.

QP layout (condensed): the states are eliminated, ``x[k+1] = x[0] - (k+1) dt v_tag +
dt sum_{j<=k} u[j]``, and the decision vector is ``z = [u(0..N-1), s(1..N)]``, each block
stored step-major as ``(N, 2)`` (index ``2 k + axis``). Against the sparse form with the
states as variables and the dynamics as equality rows, this halves the warm-started ADMM
iterations on a tracking run (a change of ``x[0]`` no longer has to travel down a chain of
equality rows), which outweighs its denser factor at N = 20. ``P`` and ``A`` are built once;
:meth:`FovMpc.solve` only rewrites the vectors ``q`` (depends on ``x[0]``, ``v_tag`` and
``u[-1]``) and ``l``/``u`` (depend on ``x[0]``, ``v_tag`` and ``b``), then solves
warm-started from the previous solution.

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
    prediction is the exact roll-out of the (clipped) plan through the model, so
    ``x[k+1] = x[k] + dt (u[k] - v_tag)`` holds to rounding. On a fallback the plan holds the
    fallback command over the whole horizon.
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
        step = mpc.solve(np.array([1.0, -0.5]), np.array([0.5, 0.0]), np.zeros(2), bound)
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
        # Condensed prediction: x[k+1] = c[k] + dt sum_{j<=k} u[j], with the free response
        # c[k] = x0 - (k+1) dt v_tag; "cumulative" is that running sum as a matrix.
        cumulative = np.kron(np.tril(np.ones((n, n))), eye_axes)
        # sum_k (u_k - u_{k-1})^2 with u_{-1} fixed: D'D, D the first-difference matrix.
        first_difference = np.eye(n) - np.eye(n, k=-1)
        rate_hessian = np.kron(first_difference.T @ first_difference, eye_axes)
        input_hessian = (
            cfg.position_weight * dt * dt * cumulative.T @ cumulative
            + cfg.effort_weight * np.eye(block)
            + cfg.rate_weight * rate_hessian
        )
        # OSQP minimises 1/2 z'Pz + q'z, hence the factors 2.
        hessian = sparse.block_diag([sparse.csc_matrix(2.0 * input_hessian), zeros], format="csc")
        # The free response c[k] = x0 - (k+1) dt v_tag, stacked, as a matrix of [x0, v_tag].
        steps = np.arange(1, n + 1, dtype=float)[:, None]
        free_response = np.hstack(
            [np.kron(np.ones((n, 1)), eye_axes), np.kron(-dt * steps, eye_axes)]
        )

        # The soft-box and slack rows are scaled by W / 30: their multipliers are bounded by
        # W = 1000, far above the others, and unscaled ADMM needed about 5x more iterations
        # (p99); OSQP's Ruiz equilibration balances the matrix, not the multipliers.
        soft = self._soft_row_scale = cfg.slack_weight / 30.0
        soft_prediction = sparse.csc_matrix(soft * dt * cumulative)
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

        # q, l and u are affine in the step data d = [x0, v_tag, u_prev, b] (8 numbers); these
        # matrices give the entries that change, so a step costs three small mat-vecs.
        data_width = 4 * AXES
        x0_v_cols, u_prev_cols, bound_cols = (
            slice(0, 2 * AXES),
            slice(2 * AXES, 3 * AXES),
            slice(3 * AXES, 4 * AXES),
        )
        # q_u = 2 dt Q cumulative' c - 2 R v_tag - 2 R_diff u_prev e_0
        self._data_to_q = np.zeros((block, data_width))
        self._data_to_q[:, x0_v_cols] = (
            2.0 * cfg.position_weight * dt * cumulative.T @ free_response
        )
        self._data_to_q[:, AXES : 2 * AXES] -= (
            2.0 * cfg.effort_weight * np.kron(np.ones((n, 1)), eye_axes)
        )
        self._data_to_q[:AXES, u_prev_cols] = -2.0 * cfg.rate_weight * eye_axes
        # soft (dt cumulative u - s) <= soft (b - c);  soft (dt cumulative u + s) >= -soft (b + c)
        bound_rows = np.kron(np.ones((n, 1)), eye_axes)
        self._data_to_soft_upper = np.zeros((block, data_width))
        self._data_to_soft_upper[:, x0_v_cols] = -soft * free_response
        self._data_to_soft_upper[:, bound_cols] = soft * bound_rows
        self._data_to_soft_lower = np.zeros((block, data_width))
        self._data_to_soft_lower[:, x0_v_cols] = -soft * free_response
        self._data_to_soft_lower[:, bound_cols] = -soft * bound_rows
        self._data = np.empty(data_width)
        # Roll-out of the returned plan: x[1..N] = c + dt cumulative u.
        self._data_to_free_response = np.zeros((block, data_width))
        self._data_to_free_response[:, x0_v_cols] = free_response
        self._prediction_map = dt * cumulative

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
        # Views of the entries that change every step.
        self._q_input = self._q[self._u_cols]
        self._upper_soft = self._upper[self._soft_upper_rows]
        self._lower_soft = self._lower[self._soft_lower_rows]
        # A neutral problem (x0 = v = u_prev = 0, b = 1) makes the setup data valid.
        self._fill_vectors(np.zeros(AXES), np.zeros(AXES), np.zeros(AXES), np.ones(AXES))

        self._solver = osqp.OSQP()
        self._solver.setup(
            sparse.triu(hessian, format="csc"),
            self._q,
            constraints,
            self._lower,
            self._upper,
            **cfg.osqp_settings(),
        )
        self._last_good_primal: np.ndarray | None = None
        self._last_good_dual: np.ndarray | None = None
        self._plan_shape = (n, AXES)
        self._path_shape = (n + 1, AXES)
        self._max_speed = cfg.max_speed_mps

    def _fill_vectors(
        self, x0: np.ndarray, v_tag: np.ndarray, u_prev: np.ndarray, bound: np.ndarray
    ) -> None:
        """Write the step's data into ``q``, ``l``, ``u`` in place (no allocation)."""
        data = self._data
        data[0:2], data[2:4], data[4:6], data[6:8] = x0, v_tag, u_prev, bound
        np.dot(self._data_to_q, data, out=self._q_input)
        np.dot(self._data_to_soft_upper, data, out=self._upper_soft)
        np.dot(self._data_to_soft_lower, data, out=self._lower_soft)

    # -- per step -----------------------------------------------------------------------
    def solve(
        self,
        relative_position_m: np.ndarray,
        target_velocity_mps: np.ndarray,
        last_command_mps: np.ndarray,
        footprint_bound_m: np.ndarray,
    ) -> MpcSolution:
        """Solve one MPC step and return the command to apply now.

        Args:
            relative_position_m: x[0] = p_drone - p_target, horizontal world frame, shape (2,).
            target_velocity_mps: v_tag, the target's horizontal velocity, shape (2,).
            last_command_mps: u[-1], the command applied on the previous step, shape (2,).
            footprint_bound_m: b > 0 per world axis, e.g. from :func:`camera_footprint_bound_m`.
        """
        start = time.perf_counter()
        x0 = _vector2("relative_position_m", relative_position_m)
        v_tag = _vector2("target_velocity_mps", target_velocity_mps)
        u_prev = _vector2("last_command_mps", last_command_mps)
        bound = _vector2("footprint_bound_m", footprint_bound_m)
        if not (bound[0] > 0.0 and bound[1] > 0.0):
            raise ValueError(f"footprint_bound_m must be > 0 on both axes, got {bound.tolist()}")

        self._fill_vectors(x0, v_tag, u_prev, bound)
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
        future = predicted[1:].reshape(-1)
        np.dot(self._data_to_free_response, self._data, out=future)
        future += self._prediction_map @ plan.reshape(-1)
        max_slack_m = float((np.abs(predicted[1:]) - bound).max())
        plan.flags.writeable = False
        predicted.flags.writeable = False
        return MpcSolution(
            command_mps=plan[0],
            planned_commands_mps=plan,
            predicted_relative_positions_m=predicted,
            status=status,
            solve_time_s=time.perf_counter() - start,
            used_fallback=used_fallback,
            max_slack_m=max_slack_m if max_slack_m > 0.0 else 0.0,
            solver_iterations=int(info.iter),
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

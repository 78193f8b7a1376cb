"""Tests of the FOV-constrained MPC against closed-form and independent-solver answers."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg

from controllers.mpc import (
    FovMpc,
    MpcConfig,
    MpcSolution,
    camera_footprint_bound_m,
    vertical_fov_rad,
)

cp = pytest.importorskip("cvxpy", reason="the MPC cross-check needs cvxpy (pip install cvxpy)")

HFOV_RAD = 1.74
VFOV_RAD = vertical_fov_rad(HFOV_RAD, 640, 480)
TIGHT_CLARABEL = {
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "tol_ktratio": 1e-10,
}


# -- an independent transcription of the QP ------------------------------------------------
class CvxpyMpc:
    """The MPC QP written out term by term in CVXPY and solved by an interior-point method."""

    def __init__(self, config: MpcConfig) -> None:
        n, dt = config.horizon_steps, config.dt_s
        self.x0 = cp.Parameter(2)
        self.v_tag = cp.Parameter(2)
        self.u_prev = cp.Parameter(2)
        self.bound = cp.Parameter(2, nonneg=True)
        self.u = cp.Variable((n, 2))
        x = cp.Variable((n + 1, 2))
        s = cp.Variable((n, 2))
        cost = 0
        constraints = [x[0] == self.x0, s >= 0, cp.abs(self.u) <= config.max_speed_mps]
        for k in range(n):
            previous = self.u_prev if k == 0 else self.u[k - 1]
            constraints += [
                x[k + 1] == x[k] + dt * (self.u[k] - self.v_tag),
                x[k + 1] <= self.bound + s[k],
                x[k + 1] >= -self.bound - s[k],
            ]
            cost += (
                config.position_weight * cp.sum_squares(x[k + 1])
                + config.effort_weight * cp.sum_squares(self.u[k] - self.v_tag)
                + config.rate_weight * cp.sum_squares(self.u[k] - previous)
                + config.slack_weight * cp.sum(s[k])
            )
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        self.x = x

    def first_command(self, x0, v_tag, u_prev, bound) -> tuple[np.ndarray, np.ndarray]:
        self.x0.value, self.v_tag.value, self.u_prev.value, self.bound.value = (
            x0,
            v_tag,
            u_prev,
            bound,
        )
        # Clarabel's default 1e-8 relative gap is loose for objectives of 1e4-1e5 (errors of
        # 2e-3 m/s were seen); SCS at 1e-9 and OSQP at 1e-9 agree with these settings.
        self.problem.solve(solver=cp.CLARABEL, **TIGHT_CLARABEL)
        assert self.problem.status == cp.OPTIMAL
        return self.u.value[0].copy(), self.x.value.copy()


def random_case(rng: np.random.Generator, max_speed_mps: float) -> tuple[np.ndarray, ...]:
    x0 = rng.uniform(-4.0, 4.0, 2)
    v_tag = rng.uniform(-1.2, 1.2, 2) * max_speed_mps
    u_prev = rng.uniform(-1.0, 1.0, 2) * max_speed_mps
    bound = rng.uniform(0.05, 3.0, 2)
    return x0, v_tag, u_prev, bound


@pytest.mark.parametrize("max_speed_mps", [10.0, 1.0])
def test_first_command_matches_cvxpy_on_random_cases(max_speed_mps: float) -> None:
    config = MpcConfig(max_speed_mps=max_speed_mps)
    mpc, reference = FovMpc(config), CvxpyMpc(config)
    rng = np.random.default_rng(12 if max_speed_mps > 5 else 34)
    footprint_active = speed_active = 0
    errors = []
    for _ in range(100):
        x0, v_tag, u_prev, bound = random_case(rng, max_speed_mps)
        expected, expected_path = reference.first_command(x0, v_tag, u_prev, bound)
        step = mpc.solve(x0, v_tag, u_prev, bound)
        assert not step.used_fallback, step.status
        errors.append(np.abs(step.command_mps - expected).max())
        footprint_active += bool((np.abs(expected_path[1:]) >= bound - 1e-6).any())
        speed_active += bool(np.abs(expected).max() >= max_speed_mps - 1e-6)
    assert max(errors) < 1e-3, f"worst first-command error {max(errors):.2e} m/s"
    # The random cases must exercise both constraint types, or the check proves little.
    assert footprint_active >= 20
    assert speed_active >= 20


def lqr_first_command(config: MpcConfig, x0, v_tag, u_prev) -> np.ndarray:
    """Infinite-horizon LQR answer for the unconstrained MPC.

    With w = u - v_tag the dynamics are x[k+1] = x[k] + dt w[k]; the rate term needs the
    previous input, so the state is xi = [x; w[k-1]] and
        xi[k+1] = A xi[k] + B w[k],   A = [[I, 0], [0, 0]],   B = [[dt I], [I]].
    The stage cost of step k, written in (xi[k], w[k]) with x[k+1] substituted, is
        (x + dt w)' Q (x + dt w) + w' R w + (w - w_prev)' Rd (w - w_prev)
        = xi' diag(Q, Rd) xi + 2 xi' S w + w' (dt^2 Q + R + Rd) w,   S = [[dt Q], [-Rd]].
    """
    dt, eye = config.dt_s, np.eye(2)
    q, r, rd = config.position_weight * eye, config.effort_weight * eye, config.rate_weight * eye
    zero = np.zeros((2, 2))
    a = np.block([[eye, zero], [zero, zero]])
    b = np.vstack([dt * eye, eye])
    state_cost = scipy.linalg.block_diag(q, rd)
    input_cost = dt * dt * q + r + rd
    cross = np.vstack([dt * q, -rd])
    p = scipy.linalg.solve_discrete_are(a, b, state_cost, input_cost, s=cross)
    gain = np.linalg.solve(input_cost + b.T @ p @ b, b.T @ p @ a + cross.T)
    xi = np.concatenate([x0, u_prev - v_tag])
    return v_tag - gain @ xi


def test_long_unconstrained_horizon_reproduces_lqr_gain() -> None:
    config = MpcConfig(
        horizon_steps=200, max_speed_mps=1e6, eps_abs=1e-8, eps_rel=1e-8, max_iter=100_000
    )
    mpc = FovMpc(config)
    huge_bound = np.full(2, 1e6)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x0, v_tag, u_prev = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
        step = mpc.solve(x0, v_tag, u_prev, huge_bound)
        assert step.status == "solved"
        np.testing.assert_allclose(
            step.command_mps, lqr_first_command(config, x0, v_tag, u_prev), atol=1e-3
        )


def test_commands_respect_speed_bound_and_prediction_obeys_dynamics() -> None:
    config = MpcConfig(max_speed_mps=2.0)
    mpc = FovMpc(config)
    rng = np.random.default_rng(7)
    for _ in range(300):
        x0, v_tag, u_prev, bound = random_case(rng, 2.0)
        x0 *= 5.0  # far outside the footprint too
        step = mpc.solve(x0, v_tag, u_prev, bound)
        assert np.abs(step.planned_commands_mps).max() <= config.max_speed_mps
        path = step.predicted_relative_positions_m
        assert path.shape == (config.horizon_steps + 1, 2)
        np.testing.assert_array_equal(path[0], x0)
        np.testing.assert_allclose(
            np.diff(path, axis=0), config.dt_s * (step.planned_commands_mps - v_tag), atol=1e-12
        )
        np.testing.assert_array_equal(step.command_mps, step.planned_commands_mps[0])
        expected_slack = max(0.0, (np.abs(path[1:]) - bound).max())
        assert step.max_slack_m == pytest.approx(expected_slack)


def test_solution_is_read_only_and_reports_time() -> None:
    step = FovMpc().solve(np.array([1.0, 0.0]), np.zeros(2), np.zeros(2), np.ones(2))
    assert isinstance(step, MpcSolution)
    assert step.solve_time_s > 0.0 and step.solver_iterations > 0
    with pytest.raises(ValueError):
        step.command_mps[0] = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        step.status = "x"  # type: ignore[misc]


def test_tag_outside_footprint_is_pulled_back_in() -> None:
    bound = np.array([0.5, 0.5])
    step = FovMpc().solve(np.array([1.5, 0.0]), np.zeros(2), np.zeros(2), bound)
    assert step.command_mps[0] < 0.0
    assert step.max_slack_m > 0.0  # the first steps cannot be inside yet
    assert np.all(np.abs(step.predicted_relative_positions_m[-1]) <= bound + 1e-6)


def test_iteration_cap_falls_back_to_previous_command() -> None:
    mpc = FovMpc(MpcConfig(max_iter=1, polishing=False, max_speed_mps=2.0))
    u_prev = np.array([3.0, -1.0])
    step = mpc.solve(np.array([2.0, -1.0]), np.array([1.0, 0.5]), u_prev, np.ones(2))
    assert step.used_fallback and step.status != "solved"
    assert mpc.fallback_count == 1
    np.testing.assert_array_equal(step.command_mps, [2.0, -1.0])  # clipped to the bound
    assert np.isfinite(step.predicted_relative_positions_m).all()
    mpc.solve(np.array([2.0, -1.0]), np.array([1.0, 0.5]), u_prev, np.ones(2))
    assert mpc.fallback_count == 2


@pytest.mark.parametrize(
    ("status_val", "status", "solution"),
    [
        (3, "primal infeasible", np.zeros(80)),
        (1, "solved", np.full(80, np.nan)),
    ],
)
def test_rejected_solver_result_falls_back_and_recovers(
    monkeypatch, status_val, status, solution
) -> None:
    mpc = FovMpc()
    args = (np.array([0.5, 0.2]), np.array([1.0, 0.0]), np.array([0.8, 0.1]), np.ones(2))
    good = mpc.solve(*args)
    real_solve = mpc._solver.solve
    fake = SimpleNamespace(
        x=solution,
        y=np.zeros(160),
        info=SimpleNamespace(status=status, status_val=status_val, status_polish=1, iter=7),
    )
    monkeypatch.setattr(mpc._solver, "solve", lambda raise_error=False: fake)
    step = mpc.solve(*args)
    assert step.used_fallback and mpc.fallback_count == 1
    assert np.isfinite(step.command_mps).all()
    np.testing.assert_array_equal(step.command_mps, args[2])
    monkeypatch.setattr(mpc._solver, "solve", real_solve)
    again = mpc.solve(*args)
    assert not again.used_fallback
    np.testing.assert_allclose(again.command_mps, good.command_mps, atol=1e-6)


@pytest.mark.parametrize(
    ("argument", "value", "match"),
    [
        ("relative_position_m", np.zeros(3), "relative_position_m must have shape"),
        ("target_velocity_mps", [np.nan, 0.0], "target_velocity_mps must be finite"),
        ("last_command_mps", np.array([np.inf, 0.0]), "last_command_mps must be finite"),
        ("footprint_bound_m", np.array([1.0, 0.0]), "footprint_bound_m must be > 0"),
        ("footprint_bound_m", np.array([[1.0, 1.0]]), r"footprint_bound_m must have shape \(2,\)"),
        ("relative_position_m", "ab", "relative_position_m must be a length-2 array"),
    ],
)
def test_bad_inputs_raise(argument, value, match) -> None:
    args = {
        "relative_position_m": np.zeros(2),
        "target_velocity_mps": np.zeros(2),
        "last_command_mps": np.zeros(2),
        "footprint_bound_m": np.ones(2),
    }
    args[argument] = value
    with pytest.raises(ValueError, match=match):
        FovMpc().solve(**args)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("horizon_steps", 0, "horizon_steps"),
        ("dt_s", -0.05, "dt_s"),
        ("max_speed_mps", 0.0, "max_speed_mps"),
        ("slack_weight", float("nan"), "slack_weight"),
        ("eps_abs", 2.0, "eps_abs"),
    ],
)
def test_config_validation_names_the_field(field, value, match) -> None:
    with pytest.raises(ValueError, match=match):
        MpcConfig(**{field: value})


# -- camera footprint ------------------------------------------------------------------
def test_vertical_fov_of_default_camera() -> None:
    assert VFOV_RAD == pytest.approx(2 * math.atan(math.tan(0.87) * 0.75))
    assert 1.4 < VFOV_RAD < 1.5


def test_footprint_at_zero_and_right_angle_yaw() -> None:
    height, margin, fraction = 4.0, 0.25, 0.8
    forward, left = height * math.tan(VFOV_RAD / 2), height * math.tan(HFOV_RAD / 2)
    bound = camera_footprint_bound_m(
        height, HFOV_RAD, VFOV_RAD, 0.0, margin_m=margin, fraction=fraction
    )
    np.testing.assert_allclose(bound, [fraction * forward - margin, fraction * left - margin])
    turned = camera_footprint_bound_m(
        height, HFOV_RAD, VFOV_RAD, math.pi / 2, margin_m=margin, fraction=fraction
    )
    np.testing.assert_allclose(turned, bound[::-1])
    # Far wider than the seed's 40-deg assumption (about 1.5-1.8 m at any height).
    assert bound.min() > 2.0


@pytest.mark.parametrize("yaw_rad", [0.1, 0.5, math.pi / 4, 1.2, 2.0, -2.7])
def test_footprint_box_is_the_largest_inscribed(yaw_rad: float) -> None:
    height = 3.0
    box = camera_footprint_bound_m(height, HFOV_RAD, VFOV_RAD, yaw_rad, margin_m=0.0, fraction=1.0)
    forward, left = height * math.tan(VFOV_RAD / 2), height * math.tan(HFOV_RAD / 2)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)

    def inside(bx, by):
        """Whether the boxes with half extents (bx, by) (arrays) fit in the footprint."""
        # The extreme corners along each body axis decide: |bx c| + |by s| etc.
        along_forward = np.abs(bx * c) + np.abs(by * s)
        along_left = np.abs(bx * s) + np.abs(by * c)
        return (along_forward <= forward + 1e-9) & (along_left <= left + 1e-9)

    corners = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]]) * box
    assert np.all(np.abs(corners @ [c, s]) <= forward + 1e-9)
    assert np.all(np.abs(corners @ [-s, c]) <= left + 1e-9)
    # Brute force: no inscribed box on a fine grid has a larger area.
    grid = np.linspace(0.0, max(forward, left), 600)
    bx, by = np.meshgrid(grid, grid)
    best = (bx * by)[inside(bx, by)].max()
    assert box[0] * box[1] >= best - 1e-9
    assert box[0] * box[1] <= best * 1.02  # and the grid gets close to it


def test_footprint_floor_and_monotonic_in_height() -> None:
    low = camera_footprint_bound_m(0.1, HFOV_RAD, VFOV_RAD, 0.3)
    np.testing.assert_array_equal(low, [0.05, 0.05])
    heights = np.linspace(0.5, 8.0, 20)
    bounds = np.array([camera_footprint_bound_m(h, HFOV_RAD, VFOV_RAD, 0.3) for h in heights])
    assert np.all(np.diff(bounds, axis=0) >= 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"height_above_pad_m": -1.0}, "height_above_pad_m"),
        ({"hfov_rad": math.pi}, "hfov_rad"),
        ({"vfov_rad": 0.0}, "vfov_rad"),
        ({"yaw_rad": float("inf")}, "yaw_rad"),
        ({"fraction": 1.5}, "fraction"),
        ({"margin_m": -0.1}, "margin_m"),
        ({"minimum_bound_m": 0.0}, "minimum_bound_m"),
    ],
)
def test_footprint_bad_inputs_raise(kwargs, match) -> None:
    arguments = {
        "height_above_pad_m": 2.0,
        "hfov_rad": HFOV_RAD,
        "vfov_rad": VFOV_RAD,
        "yaw_rad": 0.0,
    }
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=match):
        camera_footprint_bound_m(**arguments)

"""Tests of the FOV-constrained MPC against closed-form and independent-solver answers."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from controllers.mpc import (
    IDENTIFIED_VELOCITY_LAG_S,
    FovMpc,
    MpcConfig,
    MpcSolution,
    camera_footprint_bound_m,
    steady_turn_feedforward,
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
def lag_step(config: MpcConfig) -> tuple[float, float]:
    """``(a, beta)`` from the matrix exponential of ``dp/dt = v``, ``tau dv/dt = u - v``.

    Per axis, state ``[p, v]`` and input ``u``: the zero-order-hold discretisation is
    ``expm([[A, B], [0, 0]] dt)``; its ``v``-row gives ``a`` and ``1 - a``, its ``p``-row
    ``beta`` and ``dt - beta``.
    """
    tau, dt = config.velocity_lag_s, config.dt_s
    if tau == 0.0:
        return 0.0, 0.0
    augmented = np.array([[0.0, 1.0, 0.0], [0.0, -1.0 / tau, 1.0 / tau], [0.0, 0.0, 0.0]])
    step = scipy.linalg.expm(augmented * dt)
    np.testing.assert_allclose(step[0, 1] + step[0, 2], dt, rtol=1e-12)
    return float(step[1, 1]), float(step[0, 1])


def rotation(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s], [s, c]])


def tag_steps(config: MpcConfig, v_tag: np.ndarray, yaw_rate: float) -> np.ndarray:
    """The target's displacement over each step, integrated numerically, shape (N, 2)."""
    dt = config.dt_s
    return np.array([
        scipy.integrate.quad_vec(lambda t: rotation(yaw_rate * t) @ v_tag, k * dt, (k + 1) * dt,
                                 epsabs=1e-13, epsrel=1e-13)[0]
        for k in range(config.horizon_steps)
    ])


def feedforward(config: MpcConfig, v_tag: np.ndarray, yaw_rate: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(u_bar, v_bar)`` from the two defining equations as one 4x4 real linear system."""
    a, beta = lag_step(config)
    dt, eye = config.dt_s, np.eye(2)
    sweep = tag_steps(dataclasses.replace(config, horizon_steps=1), v_tag, yaw_rate)[0]
    # [Rot(theta) - a I, -(1 - a) I; beta I, (dt - beta) I] [v_bar; u_bar] = [0; S v_tag]
    system = np.block([[rotation(yaw_rate * dt) - a * eye, -(1.0 - a) * eye],
                       [beta * eye, (dt - beta) * eye]])
    solution = np.linalg.solve(system, np.concatenate([np.zeros(2), sweep]))
    return solution[2:], solution[:2]


class CvxpyMpc:
    """The MPC QP written out term by term in CVXPY and solved by an interior-point method."""

    def __init__(self, config: MpcConfig) -> None:
        n = config.horizon_steps
        self.config = config
        self.x0 = cp.Parameter(2)
        self.v0 = cp.Parameter(2)
        self.u_prev = cp.Parameter(2)
        self.bound = cp.Parameter(2, nonneg=True)
        self.displacement = cp.Parameter((n, 2))  # target motion over each step
        self.u_ff = cp.Parameter((n + 1, 2))  # u_ff[-1..N-1]
        self.u = cp.Variable((n, 2))
        x = cp.Variable((n + 1, 2))
        v = cp.Variable((n + 1, 2))
        s = cp.Variable((n, 2))
        a, beta = lag_step(config)
        dt = config.dt_s
        cost = 0
        constraints = [x[0] == self.x0, v[0] == self.v0, s >= 0,
                       cp.abs(self.u) <= config.max_speed_mps]
        for k in range(n):
            deviation = self.u[k] - self.u_ff[k + 1]
            previous = (self.u_prev if k == 0 else self.u[k - 1]) - self.u_ff[k]
            constraints += [
                v[k + 1] == a * v[k] + (1.0 - a) * self.u[k],
                x[k + 1] == x[k] + beta * v[k] + (dt - beta) * self.u[k] - self.displacement[k],
                x[k + 1] <= self.bound + s[k],
                x[k + 1] >= -self.bound - s[k],
            ]
            cost += (
                config.position_weight * cp.sum_squares(x[k + 1])
                + config.effort_weight * cp.sum_squares(deviation)
                + config.rate_weight * cp.sum_squares(deviation - previous)
                + config.slack_weight * cp.sum(s[k])
            )
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        self.x = x

    def first_command(self, x0, v_tag, u_prev, bound, v0, yaw_rate
                      ) -> tuple[np.ndarray, np.ndarray]:
        config = self.config
        u_bar, _ = feedforward(config, v_tag, yaw_rate)
        self.x0.value, self.u_prev.value, self.bound.value, self.v0.value = x0, u_prev, bound, v0
        self.displacement.value = tag_steps(config, v_tag, yaw_rate)
        self.u_ff.value = np.array([rotation(k * yaw_rate * config.dt_s) @ u_bar
                                    for k in range(-1, config.horizon_steps)])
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


MODELS = [
    pytest.param(0.0, 0.0, id="seed-model"),
    pytest.param(IDENTIFIED_VELOCITY_LAG_S, 1.0, id="lag-and-turn"),
]
"""(velocity_lag_s, largest |yaw rate| drawn): the seed's instant, straight-line model and
the default lagged drone with a turning target."""


@pytest.mark.parametrize(("velocity_lag_s", "max_yaw_rate"), MODELS)
@pytest.mark.parametrize("max_speed_mps", [10.0, 1.0])
def test_first_command_matches_cvxpy_on_random_cases(
    max_speed_mps: float, velocity_lag_s: float, max_yaw_rate: float
) -> None:
    config = MpcConfig(max_speed_mps=max_speed_mps, velocity_lag_s=velocity_lag_s)
    mpc, reference = FovMpc(config), CvxpyMpc(config)
    rng = np.random.default_rng(12 if max_speed_mps > 5 else 34)
    footprint_active = speed_active = 0
    errors = []
    for _ in range(60):
        x0, v_tag, u_prev, bound = random_case(rng, max_speed_mps)
        v0 = rng.uniform(-1.0, 1.0, 2) * max_speed_mps
        yaw_rate = float(rng.uniform(-max_yaw_rate, max_yaw_rate))
        expected, expected_path = reference.first_command(x0, v_tag, u_prev, bound, v0, yaw_rate)
        step = mpc.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=v0,
                         target_yaw_rate_radps=yaw_rate)
        assert not step.used_fallback, step.status
        errors.append(np.abs(step.command_mps - expected).max())
        np.testing.assert_allclose(step.predicted_relative_positions_m, expected_path,
                                   atol=5e-3)
        footprint_active += bool((np.abs(expected_path[1:]) >= bound - 1e-6).any())
        speed_active += bool(np.abs(expected).max() >= max_speed_mps - 1e-6)
    assert max(errors) < 1e-3, f"worst first-command error {max(errors):.2e} m/s"
    # The random cases must exercise both constraint types, or the check proves little.
    assert footprint_active >= 12
    assert speed_active >= 12


def test_seed_model_is_the_special_case_without_lag_and_turn() -> None:
    """tau = 0, omega = 0: x[k+1] = x[k] + dt (u[k] - v_tag), costs on u - v_tag."""
    config = MpcConfig(velocity_lag_s=0.0)
    assert lag_step(config) == (0.0, 0.0)
    rng = np.random.default_rng(3)
    mpc = FovMpc(config)
    for _ in range(20):
        x0, v_tag, u_prev, bound = random_case(rng, 10.0)
        step = mpc.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=rng.normal(0, 3, 2))
        np.testing.assert_allclose(np.diff(step.predicted_relative_positions_m, axis=0),
                                   config.dt_s * (step.planned_commands_mps - v_tag),
                                   atol=1e-12)
        np.testing.assert_allclose(step.feedforward_mps, v_tag, atol=1e-12)


def lqr_gain(config: MpcConfig) -> np.ndarray:
    """Infinite-horizon LQR gain of the unconstrained MPC in its error coordinates.

    With e = v - v_ff and d = u - u_ff the dynamics are time-invariant (module docstring),
        x[k+1] = x[k] + beta e[k] + (dt - beta) d[k],   e[k+1] = a e[k] + (1 - a) d[k];
    the rate term needs the previous deviation, so the state is xi = [x; e; d[k-1]] and
        xi[k+1] = A xi[k] + B d[k],  A = [[I, beta I, 0], [0, a I, 0], [0, 0, 0]],
        B = [[(dt - beta) I], [(1 - a) I], [I]].
    The stage cost of step k in (xi[k], d[k]), with x[k+1] = C xi + (dt - beta) d,
    C = [I, beta I, 0], and E = [0, 0, I] picking d[k-1], is
        (C xi + D d)' Q (C xi + D d) + d' R d + (d - E xi)' Rd (d - E xi),  D = (dt - beta) I,
        = xi' (C'QC + E'Rd E) xi + 2 xi' (C'QD - E'Rd) d + d' (D'QD + R + Rd) d.
    """
    a, beta = lag_step(config)
    dt, eye, zero = config.dt_s, np.eye(2), np.zeros((2, 2))
    q, r, rd = (w * eye for w in (config.position_weight, config.effort_weight,
                                  config.rate_weight))
    a_matrix = np.block([[eye, beta * eye, zero], [zero, a * eye, zero], [zero, zero, zero]])
    b_matrix = np.vstack([(dt - beta) * eye, (1.0 - a) * eye, eye])
    c_matrix = np.hstack([eye, beta * eye, zero])
    e_matrix = np.hstack([zero, zero, eye])
    d_matrix = (dt - beta) * eye
    state_cost = c_matrix.T @ q @ c_matrix + e_matrix.T @ rd @ e_matrix
    input_cost = d_matrix.T @ q @ d_matrix + r + rd
    cross = c_matrix.T @ q @ d_matrix - e_matrix.T @ rd
    p = scipy.linalg.solve_discrete_are(a_matrix, b_matrix, state_cost, input_cost, s=cross)
    return np.linalg.solve(input_cost + b_matrix.T @ p @ b_matrix,
                           b_matrix.T @ p @ a_matrix + cross.T)


@pytest.mark.parametrize(("velocity_lag_s", "max_yaw_rate"), MODELS)
def test_long_unconstrained_horizon_reproduces_lqr_gain(
    velocity_lag_s: float, max_yaw_rate: float
) -> None:
    config = MpcConfig(horizon_steps=200, max_speed_mps=1e6, eps_abs=1e-8, eps_rel=1e-8,
                       max_iter=100_000, velocity_lag_s=velocity_lag_s)
    mpc = FovMpc(config)
    gain = lqr_gain(config)
    huge_bound = np.full(2, 1e6)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x0, v_tag, u_prev = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
        v0 = rng.uniform(-5, 5, 2)
        yaw_rate = float(rng.uniform(-max_yaw_rate, max_yaw_rate))
        step = mpc.solve(x0, v_tag, u_prev, huge_bound, drone_velocity_mps=v0,
                         target_yaw_rate_radps=yaw_rate)
        assert step.status == "solved"
        # The answer is the feed-forward plus the fixed feedback of the error state.
        u_bar, v_bar = feedforward(config, v_tag, yaw_rate)
        previous_feedforward = rotation(-yaw_rate * config.dt_s) @ u_bar
        xi = np.concatenate([x0, v0 - v_bar, u_prev - previous_feedforward])
        np.testing.assert_allclose(step.feedforward_mps, u_bar, atol=1e-12)
        np.testing.assert_allclose(step.command_mps, u_bar - gain @ xi, atol=1e-3)


@pytest.mark.parametrize("yaw_rate", [0.0, 0.4, -1.5])
def test_commands_respect_speed_bound_and_prediction_obeys_dynamics(yaw_rate: float) -> None:
    config = MpcConfig(max_speed_mps=2.0)
    a, beta = lag_step(config)
    dt = config.dt_s
    mpc = FovMpc(config)
    rng = np.random.default_rng(7)
    for _ in range(100):
        x0, v_tag, u_prev, bound = random_case(rng, 2.0)
        x0 *= 5.0  # far outside the footprint too
        v0 = rng.uniform(-3.0, 3.0, 2)
        step = mpc.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=v0,
                         target_yaw_rate_radps=yaw_rate)
        assert np.abs(step.planned_commands_mps).max() <= config.max_speed_mps
        path = step.predicted_relative_positions_m
        assert path.shape == (config.horizon_steps + 1, 2)
        np.testing.assert_array_equal(path[0], x0)
        # Roll the plan out through the model, step by step.
        x, v = x0.copy(), v0.copy()
        displacement = tag_steps(config, v_tag, yaw_rate)
        for k, u in enumerate(step.planned_commands_mps):
            x = x + beta * v + (dt - beta) * u - displacement[k]
            v = a * v + (1.0 - a) * u
            np.testing.assert_allclose(path[k + 1], x, atol=1e-9)
        np.testing.assert_array_equal(step.command_mps, step.planned_commands_mps[0])
        expected_slack = max(0.0, (np.abs(path[1:]) - bound).max())
        assert step.max_slack_m == pytest.approx(expected_slack)


def test_drone_velocity_defaults_to_the_last_command() -> None:
    mpc = FovMpc()
    args = (np.array([0.4, -0.2]), np.array([2.0, 1.0]), np.array([1.5, 0.5]), np.ones(2))
    implicit = mpc.solve(*args, target_yaw_rate_radps=0.3)
    explicit = FovMpc().solve(*args, drone_velocity_mps=args[2], target_yaw_rate_radps=0.3)
    np.testing.assert_allclose(implicit.command_mps, explicit.command_mps, atol=1e-9)


# -- the feed-forward and the steady turn ---------------------------------------------------
@pytest.mark.parametrize("velocity_lag_s", [0.0, 0.1, 0.36, 1.0])
@pytest.mark.parametrize("yaw_rate", [0.0, 0.3, -0.8, 2.5])
def test_steady_turn_feedforward_solves_its_equations(velocity_lag_s, yaw_rate) -> None:
    config = MpcConfig(velocity_lag_s=velocity_lag_s)
    v_tag = np.array([3.0, -1.0])
    u_bar, v_bar = steady_turn_feedforward(v_tag, yaw_rate, config.dt_s, velocity_lag_s)
    expected_u, expected_v = feedforward(config, v_tag, yaw_rate)
    np.testing.assert_allclose(u_bar, expected_u, atol=1e-12)
    np.testing.assert_allclose(v_bar, expected_v, atol=1e-12)
    if yaw_rate == 0.0:
        np.testing.assert_allclose(u_bar, v_tag, atol=1e-12)
    # Nearly the continuous-time u = v + tau dv/dt, which leads by atan(tau omega) and is
    # longer by hypot(1, tau omega), plus half a step of turn for the command held over it.
    lead = math.atan2(v_tag[0] * u_bar[1] - v_tag[1] * u_bar[0], v_tag @ u_bar)
    continuous = velocity_lag_s * yaw_rate
    assert lead == pytest.approx(math.atan(continuous) + 0.5 * yaw_rate * config.dt_s,
                                 abs=1e-3)
    assert np.hypot(*u_bar) / np.hypot(*v_tag) == pytest.approx(math.hypot(1.0, continuous),
                                                                 rel=2e-3)


def circle_offsets(config: MpcConfig, plant_lag_s: float, speed_mps: float, radius_m: float,
                   predict_turn: bool, seconds: float = 30.0, bound_m: float = 3.0
                   ) -> np.ndarray:
    """Close the loop around a lagged drone chasing a pad on a counter-clockwise circle.

    The plant is the MPC's model with the lag ``plant_lag_s`` (integrated exactly, see
    :func:`lag_step`); the pad's position and velocity are exact. Returns the offsets
    ``p_drone - p_pad`` of the last 5 s, shape (100, 2).
    """
    mpc = FovMpc(config)
    a, beta = lag_step(dataclasses.replace(config, velocity_lag_s=plant_lag_s))
    dt, omega = config.dt_s, speed_mps / radius_m

    def pad(t: float) -> tuple[np.ndarray, np.ndarray]:
        angle = omega * t
        return (radius_m * np.array([math.sin(angle), -math.cos(angle)]),
                speed_mps * np.array([math.cos(angle), math.sin(angle)]))

    position, velocity = np.array([0.3, -radius_m - 0.2]), np.array([speed_mps, 0.0])
    command = velocity.copy()
    offsets = []
    for k in range(round(seconds / dt)):
        pad_position, pad_velocity = pad(k * dt)
        command = mpc.solve(position - pad_position, pad_velocity, command,
                            np.full(2, bound_m), drone_velocity_mps=velocity,
                            target_yaw_rate_radps=omega if predict_turn else 0.0
                            ).command_mps.copy()
        position = position + beta * velocity + (dt - beta) * command
        velocity = a * velocity + (1.0 - a) * command
        offsets.append(position - pad((k + 1) * dt)[0])
    return np.array(offsets[-100:])


@pytest.mark.parametrize(("speed_mps", "radius_m"), [(3.0, 6.0), (2.5, 12.0), (4.0, 8.0)])
def test_pad_on_a_circle_is_tracked_without_steady_offset(speed_mps, radius_m) -> None:
    config = MpcConfig(velocity_lag_s=IDENTIFIED_VELOCITY_LAG_S)
    tau = config.velocity_lag_s
    new = circle_offsets(config, tau, speed_mps, radius_m, predict_turn=True)
    assert np.hypot(*new.T).max() < 1e-4
    # The seed's model on the same lagged drone settles outside the turn.
    seed_config = dataclasses.replace(config, velocity_lag_s=0.0)
    old = circle_offsets(seed_config, tau, speed_mps, radius_m, predict_turn=False)
    outward = np.einsum("ij,ij->i", old, old) ** 0.5
    assert np.median(outward) > 0.1
    if speed_mps**2 / radius_m >= 1.5:  # 1.5 m/s^2 and more: decimetres
        assert np.median(outward) > 0.3


def test_circle_offset_without_the_lag_model_or_the_turn_model() -> None:
    # Each half of the model removes part of the offset; only both remove all of it.
    config = MpcConfig(velocity_lag_s=IDENTIFIED_VELOCITY_LAG_S)
    tau = config.velocity_lag_s
    turn_only = circle_offsets(dataclasses.replace(config, velocity_lag_s=0.0), tau, 3.0, 6.0,
                               predict_turn=True)
    lag_only = circle_offsets(config, tau, 3.0, 6.0, predict_turn=False)
    assert np.median(np.hypot(*turn_only.T)) > 0.1
    assert np.median(np.hypot(*lag_only.T)) > 0.1


@pytest.mark.parametrize("lag_error", [-0.3, -0.1, 0.1, 0.3])
def test_a_wrong_lag_leaves_an_offset_proportional_to_the_error(lag_error: float) -> None:
    # On a drone slower or faster than modelled the feed-forward leads by the wrong angle:
    # the offset is about a_c |delta tau| / k_x, k_x = 0.94 /s the MPC's position gain
    # (lqr_gain), and always well below the seed model's on the same drone.
    config = MpcConfig(velocity_lag_s=IDENTIFIED_VELOCITY_LAG_S)
    plant_lag_s = (1.0 + lag_error) * config.velocity_lag_s
    offset = np.median(np.hypot(*circle_offsets(config, plant_lag_s, 3.0, 6.0, True).T))
    position_gain = lqr_gain(config)[0, 0]
    expected = 1.5 * abs(lag_error) * config.velocity_lag_s / position_gain
    assert offset == pytest.approx(expected, rel=0.1)
    seed_config = dataclasses.replace(config, velocity_lag_s=0.0)
    seed = np.median(np.hypot(*circle_offsets(seed_config, plant_lag_s, 3.0, 6.0, False).T))
    assert offset < 0.5 * seed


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
        ("drone_velocity_mps", np.array([0.0, np.nan]), "drone_velocity_mps must be finite"),
        ("target_yaw_rate_radps", float("nan"), "target_yaw_rate_radps must be a finite"),
        ("target_yaw_rate_radps", "fast", "target_yaw_rate_radps must be a finite"),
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
        ("velocity_lag_s", -0.1, "velocity_lag_s"),
        ("velocity_lag_s", 6.0, "velocity_lag_s"),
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


def test_reset_makes_the_next_solve_independent_of_the_past() -> None:
    # Solves in an earlier episode leave OSQP warm-started and with an adapted rho; after
    # reset() the first solve is bit-identical to a fresh solver's.
    rng = np.random.default_rng(7)
    problems = [(rng.normal(0, 1, 2), rng.normal(0, 2, 2), rng.normal(0, 1, 2),
                 np.abs(rng.normal(1, 0.3, 2)) + 0.2) for _ in range(30)]
    used = FovMpc()
    for x0, v_tag, u_prev, bound in problems:
        used.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=u_prev)
    x0, v_tag, u_prev, bound = problems[0]
    used.reset()
    after_reset = used.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=u_prev)
    fresh_mpc = FovMpc()
    fresh = fresh_mpc.solve(x0, v_tag, u_prev, bound, drone_velocity_mps=u_prev)
    np.testing.assert_array_equal(after_reset.command_mps, fresh.command_mps)
    # The whole solver state, not just the (polished) answer: the same iterate.
    np.testing.assert_array_equal(used._solver.solve(raise_error=False).x,
                                  fresh_mpc._solver.solve(raise_error=False).x)

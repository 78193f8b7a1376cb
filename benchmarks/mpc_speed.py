"""Solve-time benchmark of the reference MPC (``controllers/mpc.py``) against CVXPY.

Three ways of solving the same QP on the same closed-loop-like sequence of states:

(a) ``FovMpc``: the sparse QP built once in OSQP, only vectors updated, warm-started; the
    whole ``solve`` call is timed (validation, update, OSQP, roll-out);
(b) the same QP in CVXPY with ``cp.Parameter`` (compiled once, OSQP backend, warm start,
    the same tolerances and polishing as (a));
(c) the reference implementation's way: the CVXPY problem rebuilt and solved every step
    (OSQP backend), on an evenly spaced subset of the steps because it is slow.

The sequence is a tracking run (the seed's scenario, harder): the rover starts 5 m, 5 m
away at 0.5 m/s and speeds up to 8 m/s while weaving; the drone descends from 8 m to
0.6 m, yaws with the rover, flies the MPC's commands through a first-order velocity lag and
sees the tag with noise, its own velocity with noise and the rover's turn rate with IMU
noise; every 12.5 s the relative position jumps by 3 m (a tag re-fix or a gust). It is
generated once in closed loop, then replayed to each solver, so warm starts see the slowly
varying states of a real run. The CVXPY problems are the same QP as ``FovMpc``'s (the
lagged drone and the turning target of ``controllers/mpc.py``); the target's displacement
and the feed-forward, which depend on the turn rate nonlinearly, are computed with numpy
each step and passed as parameters.

(a0) is ``FovMpc`` with the seed's model (no lag, straight-line target) on the same
sequence, alternating with (a): the cost of the lag and turn model, measured in one run.

Run from the repository root::

    python benchmarks/mpc_speed.py            # writes results/benchmarks/mpc_speed.{json,md}
    python benchmarks/mpc_speed.py --steps 300 --rebuild-samples 10   # quick look
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from controllers.mpc import (  # noqa: E402
    FovMpc,
    MpcConfig,
    camera_footprint_bound_m,
    lag_coefficients,
    steady_turn_feedforward,
    vertical_fov_rad,
)

try:
    import cvxpy as cp
except ImportError as error:  # pragma: no cover - depends on the environment
    raise SystemExit("benchmarks/mpc_speed.py compares against CVXPY: pip install cvxpy") from error

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover - progress bars are optional

    def tqdm(iterable, **_):  # type: ignore[no-redef]
        return iterable


HFOV_RAD = 1.74
VFOV_RAD = vertical_fov_rad(HFOV_RAD, 640, 480)
IMU_NOISE_RADPS = 0.02
"""White noise on the rover yaw rate the sequence feeds the MPC (the env's IMU default)."""
VELOCITY_NOISE_MPS = 0.03
"""White noise on the drone velocity the sequence feeds the MPC (the env's odometry)."""
GOALS = {
    "median_ms": 0.3,
    "p99_ms": 1.0,
    "speedup_vs_parametrised": 15.0,
    "speedup_vs_rebuilt": 500.0,
}
HOT_BLOCK_STEPS = 100
"""(a) and (b) alternate in blocks of this many steps for the headline numbers."""
JUMP_PERIOD_S = 12.5
"""This often the relative position jumps by JUMP_M in a random direction (a tag re-fix or a
gust), so that transients with the footprint and speed bounds active are part of the run."""
JUMP_M = 3.0
OUTPUT_DIR = REPO_ROOT / "results" / "benchmarks"


def tracking_sequence(config: MpcConfig, steps: int, seed: int) -> list[tuple]:
    """MPC inputs ``(x0, v_tag, u_prev, b, v0, omega)`` of a closed-loop tracking run.

    The drone's velocity follows the command through the MPC's own lag
    (``config.velocity_lag_s``) plus noise.
    """
    rng = np.random.default_rng(seed)
    mpc = FovMpc(config)
    dt = config.dt_s
    lag_a, lag_beta = lag_coefficients(dt, config.velocity_lag_s)
    rover_position = np.array([5.0, 5.0])
    drone_position = np.zeros(2)
    drone_velocity = np.zeros(2)
    command = np.zeros(2)
    smoothed_velocity = np.zeros(2)
    duration_s = steps * dt
    jump_every_steps = max(1, round(JUMP_PERIOD_S / dt))
    cases = []
    for step in range(steps):
        t = step * dt
        ramp = min(1.0, t / (0.4 * duration_s))
        speed = 0.5 + 7.5 * ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep 0.5 -> 8 m/s
        heading = 0.8 + 0.3 * math.sin(2.0 * math.pi * t / 50.0)
        heading_rate = 0.3 * 2.0 * math.pi / 50.0 * math.cos(2.0 * math.pi * t / 50.0)
        rover_velocity = speed * np.array([math.cos(heading), math.sin(heading)])
        height = 8.0 - 7.4 * step / max(1, steps - 1)
        # Tag-relative measurement and an EMA-smoothed velocity estimate, as in the seed.
        measured = drone_position - rover_position + rng.normal(0.0, 0.03 + 0.01 * height, 2)
        smoothed_velocity = (
            0.15 * (rover_velocity + rng.normal(0.0, 0.3, 2)) + 0.85 * smoothed_velocity
        )
        bound = camera_footprint_bound_m(height, HFOV_RAD, VFOV_RAD, heading)
        case = (measured, smoothed_velocity.copy(), command.copy(), bound,
                drone_velocity + rng.normal(0.0, VELOCITY_NOISE_MPS, 2),
                heading_rate + float(rng.normal(0.0, IMU_NOISE_RADPS)))
        cases.append(case)
        command = mpc.solve(*case).command_mps.copy()
        drone_position = drone_position + lag_beta * drone_velocity + (dt - lag_beta) * command
        drone_velocity = lag_a * drone_velocity + (1.0 - lag_a) * command + rng.normal(
            0.0, 0.05, 2
        )
        if step > 0 and step % jump_every_steps == 0:  # the tag estimate re-fixes, or a gust
            angle = rng.uniform(0.0, 2.0 * math.pi)
            drone_position = drone_position + JUMP_M * np.array([math.cos(angle), math.sin(angle)])
        rover_position = rover_position + rover_velocity * dt
    return cases


PARAMETER_NAMES = ("x0", "v0", "u_prev", "bound", "displacement", "feedforward")


def model_data(config: MpcConfig, case: tuple) -> dict[str, np.ndarray]:
    """The QP's data for one case: the measured vectors, the target's displacement over each
    step (N, 2) and the feed-forward ``u_ff[-1..N-1]`` (N + 1, 2), computed with numpy."""
    x0, v_tag, u_prev, bound, v0, yaw_rate = case
    n, dt = config.horizon_steps, config.dt_s
    theta = yaw_rate * dt
    angles = theta * np.arange(-1, n)
    cos, sin = np.cos(angles), np.sin(angles)
    u_bar, _ = steady_turn_feedforward(v_tag, yaw_rate, dt, config.velocity_lag_s)
    feedforward = np.stack([cos * u_bar[0] - sin * u_bar[1], sin * u_bar[0] + cos * u_bar[1]], 1)
    # S = integral_0^dt Rot(omega t) dt = [[sin, -(1 - cos)], [1 - cos, sin]] / omega.
    if abs(theta) > 1e-9:
        along, across = math.sin(theta) / yaw_rate, (1.0 - math.cos(theta)) / yaw_rate
    else:
        along, across = dt, 0.0
    step0 = np.array([along * v_tag[0] - across * v_tag[1], across * v_tag[0] + along * v_tag[1]])
    cos, sin = cos[1:], sin[1:]
    displacement = np.stack([cos * step0[0] - sin * step0[1], sin * step0[0] + cos * step0[1]], 1)
    return {"x0": x0, "v0": v0, "u_prev": u_prev, "bound": bound,
            "displacement": displacement, "feedforward": feedforward}


def cvxpy_problem(config: MpcConfig) -> tuple[cp.Problem, dict[str, cp.Parameter], cp.Variable]:
    """The MPC QP in CVXPY, parametrised in the data of :func:`model_data` (DPP)."""
    n = config.horizon_steps
    parameters = {
        "x0": cp.Parameter(2), "v0": cp.Parameter(2), "u_prev": cp.Parameter(2),
        "bound": cp.Parameter(2, nonneg=True), "displacement": cp.Parameter((n, 2)),
        "feedforward": cp.Parameter((n + 1, 2)),
    }
    problem, u = vectorised_transcription(config, **parameters)
    return problem, parameters, u


def vectorised_transcription(
    config: MpcConfig, x0, v0, u_prev, bound, displacement, feedforward
) -> tuple[cp.Problem, cp.Variable]:
    """The QP with whole-horizon expressions; the data may be constants or Parameters."""
    n, dt = config.horizon_steps, config.dt_s
    a, beta = lag_coefficients(dt, config.velocity_lag_s)
    u = cp.Variable((n, 2))
    x = cp.Variable((n + 1, 2))
    v = cp.Variable((n + 1, 2))
    s = cp.Variable((n, 2), nonneg=True)
    ones = np.ones((n, 1))
    b_rows = ones @ cp.reshape(bound, (1, 2), order="C")
    deviation = u - feedforward[1:]
    previous = cp.vstack([cp.reshape(u_prev, (1, 2), order="C"), u[:-1]]) - feedforward[:-1]
    cost = (
        config.position_weight * cp.sum_squares(x[1:])
        + config.effort_weight * cp.sum_squares(deviation)
        + config.rate_weight * cp.sum_squares(deviation - previous)
        + config.slack_weight * cp.sum(s)
    )
    constraints = [
        x[0] == x0,
        v[0] == v0,
        v[1:] == a * v[:-1] + (1.0 - a) * u,
        x[1:] == x[:-1] + beta * v[:-1] + (dt - beta) * u - displacement,
        cp.abs(u) <= config.max_speed_mps,
        x[1:] <= b_rows + s,
        x[1:] >= -b_rows - s,
    ]
    return cp.Problem(cp.Minimize(cost), constraints), u


def reference_style_transcription(
    config: MpcConfig, x0, v0, u_prev, bound, displacement, feedforward
) -> tuple[cp.Problem, cp.Variable]:
    """The QP as the reference node wrote it every control tick: a loop over the horizon
    adding ``quad_form`` terms and per-step constraints (this is what CVXPY re-canonicalises)."""
    n, dt = config.horizon_steps, config.dt_s
    a, beta = lag_coefficients(dt, config.velocity_lag_s)
    q, r, r_diff = (
        w * np.eye(2) for w in (config.position_weight, config.effort_weight, config.rate_weight)
    )
    u = cp.Variable((2, n))
    x = cp.Variable((2, n + 1))
    v = cp.Variable((2, n + 1))
    s = cp.Variable((2, n))
    cost = 0
    constraints = [x[:, 0] == x0, v[:, 0] == v0]
    for k in range(n):
        deviation = u[:, k] - feedforward[k + 1]
        previous = (u_prev if k == 0 else u[:, k - 1]) - feedforward[k]
        cost += cp.quad_form(x[:, k + 1], q) + cp.quad_form(deviation, r)
        cost += cp.quad_form(deviation - previous, r_diff)
        cost += config.slack_weight * cp.sum(s[:, k])
        constraints += [
            v[:, k + 1] == a * v[:, k] + (1.0 - a) * u[:, k],
            x[:, k + 1] == x[:, k] + beta * v[:, k] + (dt - beta) * u[:, k] - displacement[k],
            cp.abs(u[:, k]) <= config.max_speed_mps,
            x[:, k + 1] <= bound + s[:, k],
            x[:, k + 1] >= -bound - s[:, k],
            s[:, k] >= 0,
        ]
    return cp.Problem(cp.Minimize(cost), constraints), u.T


def osqp_options(config: MpcConfig) -> dict[str, object]:
    """The same OSQP settings as FovMpc uses, in CVXPY's spelling."""
    return {
        "eps_abs": config.eps_abs,
        "eps_rel": config.eps_rel,
        "max_iter": config.max_iter,
        "polishing": config.polishing,
        "check_termination": config.check_termination_every,
        "polish_refine_iter": config.polish_refine_iterations,
        "adaptive_rho_interval": config.adaptive_rho_interval,
    }


def _first_command(
    config: MpcConfig, problem: cp.Problem, u: cp.Variable, u_prev: np.ndarray
) -> np.ndarray:
    """First input with the same fallback as FovMpc (previous command) on a failed solve."""
    value = u.value
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or value is None:
        value = np.array([u_prev])
    return np.clip(value[0], -config.max_speed_mps, config.max_speed_mps)


def time_a_and_b(config: MpcConfig, cases, block_steps: int) -> dict[str, np.ndarray | int]:
    """(a) and (b) alternating in blocks of ``block_steps`` steps over the same sequence.

    Alternating spreads any change of machine load over both. With large blocks each solver
    runs hot, as in a solver benchmark; with ``block_steps=1`` each (a) call follows a (b)
    call, whose work evicts (a)'s data from the CPU caches, as the simulator and the
    estimators between two MPC calls of a real control loop would.
    """
    mpc = FovMpc(config)
    seed_mpc = FovMpc(replace(config, velocity_lag_s=0.0))
    problem, parameters, u = cvxpy_problem(config)
    options = osqp_options(config)

    def solve_b(case) -> np.ndarray:
        for name, value in model_data(config, case).items():
            parameters[name].value = value
        problem.solve(solver=cp.OSQP, warm_start=True, **options)
        return _first_command(config, problem, u, case[2])

    def solve_a0(case) -> np.ndarray:
        return seed_mpc.solve(*case[:4]).command_mps  # no lag, straight line

    mpc.solve(*cases[0])  # the same warm-up for all; (b) compiles its DPP problem here
    solve_a0(cases[0])
    solve_b(cases[0])
    times_a, times_b = np.empty(len(cases)), np.empty(len(cases))
    times_a0 = np.empty(len(cases))
    commands_a, commands_b = np.empty((len(cases), 2)), np.empty((len(cases), 2))
    label = f"(a) + (b), blocks of {block_steps}"
    for first in tqdm(range(0, len(cases), block_steps), desc=label, leave=False):
        block = range(first, min(first + block_steps, len(cases)))
        for i in block:
            start = time.perf_counter()
            commands_a[i] = mpc.solve(*cases[i]).command_mps
            times_a[i] = time.perf_counter() - start
        for i in block:
            start = time.perf_counter()
            solve_a0(cases[i])
            times_a0[i] = time.perf_counter() - start
        for i in block:
            start = time.perf_counter()
            commands_b[i] = solve_b(cases[i])
            times_b[i] = time.perf_counter() - start
    return {
        "times_a": times_a,
        "times_a0": times_a0,
        "times_b": times_b,
        "commands_a": commands_a,
        "commands_b": commands_b,
        "fallbacks_a": mpc.fallback_count,
    }


def time_rebuilt(config: MpcConfig, cases, transcription) -> tuple[np.ndarray, np.ndarray]:
    """Build the problem from the step's numbers and solve it, every step (no warm start)."""
    options = osqp_options(config)
    times, commands = np.empty(len(cases)), np.empty((len(cases), 2))
    for i, case in enumerate(
        tqdm(cases, desc=f"(c) rebuilt, {transcription.__name__}", leave=False)
    ):
        start = time.perf_counter()
        problem, u = transcription(config, **model_data(config, case))
        problem.solve(solver=cp.OSQP, **options)
        commands[i] = _first_command(config, problem, u, case[2])
        times[i] = time.perf_counter() - start
    return times, commands


def interior_point_commands(config: MpcConfig, cases) -> np.ndarray:
    """Accurate first inputs (Clarabel, tight tolerances) to judge (a), (b) and (c) against."""
    problem, parameters, u = cvxpy_problem(config)
    tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-10}
    commands = np.empty((len(cases), 2))
    for i, case in enumerate(cases):
        for name, value in model_data(config, case).items():
            parameters[name].value = value
        problem.solve(solver=cp.CLARABEL, **tight)
        commands[i] = u.value[0]
    return commands


def summary_ms(times_s: np.ndarray) -> dict[str, float]:
    ms = 1e3 * times_s
    return {
        "samples": int(ms.size),
        "median_ms": float(np.median(ms)),
        "p99_ms": float(np.percentile(ms, 99)),
        "mean_ms": float(ms.mean()),
        "max_ms": float(ms.max()),
    }


def constraint_activity(config: MpcConfig, cases) -> dict[str, float]:
    """How often the footprint and speed bounds shape the plan on the replayed sequence."""
    mpc = FovMpc(config)
    footprint = speed = 0
    for case in cases:
        step = mpc.solve(*case)
        footprint += bool((np.abs(step.predicted_relative_positions_m[1:]) >= case[3] - 1e-6).any())
        speed += bool((np.abs(step.planned_commands_mps) >= config.max_speed_mps - 1e-6).any())
    return {
        "footprint_bound_active_fraction": footprint / len(cases),
        "speed_bound_active_fraction": speed / len(cases),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps", type=int, default=2000, help="closed-loop steps timed for (a) and (b)"
    )
    parser.add_argument(
        "--rebuild-samples", type=int, default=50, help="evenly spaced steps timed for (c)"
    )
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--output-dir", type=Path, default=OUTPUT_DIR)
    args = parser.parse_args()

    config = MpcConfig()
    load_before = _load_average()
    cases = tracking_sequence(config, args.steps, args.seed)
    ab = time_a_and_b(config, cases, block_steps=HOT_BLOCK_STEPS)
    ab_cold = time_a_and_b(config, cases, block_steps=1)
    subset = np.linspace(0, len(cases) - 1, args.rebuild_samples).round().astype(int)
    subset_cases = [cases[i] for i in subset]
    times_c, commands_c = time_rebuilt(config, subset_cases, reference_style_transcription)
    times_c2, commands_c2 = time_rebuilt(config, subset_cases, vectorised_transcription)
    reference = interior_point_commands(config, subset_cases)

    a, b = summary_ms(ab["times_a"]), summary_ms(ab["times_b"])
    c, c2 = summary_ms(times_c), summary_ms(times_c2)
    speedup_b = b["median_ms"] / a["median_ms"]
    speedup_c = c["median_ms"] / a["median_ms"]
    commands_a, commands_b = ab["commands_a"], ab["commands_b"]
    goals_met = {
        "median_ms": a["median_ms"] <= GOALS["median_ms"],
        "p99_ms": a["p99_ms"] <= GOALS["p99_ms"],
        "speedup_vs_parametrised": speedup_b >= GOALS["speedup_vs_parametrised"],
        "speedup_vs_rebuilt": speedup_c >= GOALS["speedup_vs_rebuilt"],
    }
    report = {
        "description": "Per-step MPC solve time, replayed closed-loop run, N=20, dt=0.05 s",
        "config": asdict(config),
        "steps": args.steps,
        "seed": args.seed,
        "a_fov_mpc_osqp": {**a, "fallbacks": ab["fallbacks_a"]},
        "a0_fov_mpc_seed_model": summary_ms(ab["times_a0"]),
        "ratio_median_a_vs_a0": a["median_ms"] / summary_ms(ab["times_a0"])["median_ms"],
        "b_cvxpy_parametrised_osqp_warm": b,
        "cold_cache_step_interleaved": {
            "a_fov_mpc_osqp": summary_ms(ab_cold["times_a"]),
            "b_cvxpy_parametrised_osqp_warm": summary_ms(ab_cold["times_b"]),
        },
        "c_cvxpy_rebuilt_reference_style_osqp": c,
        "c2_cvxpy_rebuilt_vectorised_osqp": c2,
        "speedup_median_a_vs_b": speedup_b,
        "speedup_median_a_vs_c": speedup_c,
        "speedup_median_a_vs_c2": c2["median_ms"] / a["median_ms"],
        "speedup_p99_a_vs_b": b["p99_ms"] / a["p99_ms"],
        "max_first_command_difference_a_vs_b_mps": float(np.abs(commands_a - commands_b).max()),
        "max_first_command_error_vs_interior_point_mps": {
            "a": float(np.abs(commands_a[subset] - reference).max()),
            "b": float(np.abs(commands_b[subset] - reference).max()),
            "c": float(np.abs(commands_c - reference).max()),
            "c2": float(np.abs(commands_c2 - reference).max()),
        },
        "constraint_activity": constraint_activity(config, cases),
        "goals": GOALS,
        "goals_met": goals_met,
        "environment": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "processor": platform.processor() or "unknown",
            "cpu_count": _cpu_count(),
            "load_average_1min_before_after": [load_before, _load_average()],
            "numpy": np.__version__,
            "cvxpy": cp.__version__,
            "osqp": _osqp_version(),
        },
    }
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "mpc_speed.json").write_text(json.dumps(report, indent=2) + "\n")
    markdown = _markdown(report)
    (args.output_dir / "mpc_speed.md").write_text(markdown)
    print(markdown)


def _markdown(report: dict) -> str:
    a, b = report["a_fov_mpc_osqp"], report["b_cvxpy_parametrised_osqp_warm"]
    c = report["c_cvxpy_rebuilt_reference_style_osqp"]
    c2 = report["c2_cvxpy_rebuilt_vectorised_osqp"]
    cold = report["cold_cache_step_interleaved"]
    met = {name: "met" if ok else "NOT met" for name, ok in report["goals_met"].items()}
    activity = report["constraint_activity"]
    footprint_pct = 100 * activity["footprint_bound_active_fraction"]
    speed_pct = 100 * activity["speed_bound_active_fraction"]
    errors = report["max_first_command_error_vs_interior_point_mps"]
    difference_ab = report["max_first_command_difference_a_vs_b_mps"]
    env = report["environment"]
    load = env["load_average_1min_before_after"][0]

    def row(name: str, stats: dict) -> str:
        numbers = f"{stats['median_ms']:.3f} | {stats['p99_ms']:.3f} | {stats['max_ms']:.3f}"
        return f"| {name} | {stats['samples']} | {numbers} |"

    lines = [
        "# MPC solve time (N = 20, dt = 0.05 s, lagged drone, turning target)",
        "",
        f"Replayed closed-loop tracking sequence, {report['steps']} steps, seed {report['seed']} "
        "(rover 0.5 -> 8 m/s, drone 8 -> 0.6 m, a 3 m jump every 12.5 s): footprint bound "
        f"active on {footprint_pct:.0f} % of the steps, speed bound on {speed_pct:.0f} %. "
        f"Python {env['python']}, OSQP {env['osqp']}, CVXPY {env['cvxpy']}, "
        f"{env['cpu_count']} CPUs, 1-min load {load:.2f}. (a) and (b) alternate in blocks of "
        f"{HOT_BLOCK_STEPS} steps; (c) and (c2) run on evenly spaced steps.",
        "",
        "| solver | samples | median (ms) | p99 (ms) | max (ms) |",
        "|---|---:|---:|---:|---:|",
        row("(a) FovMpc: OSQP direct, vectors updated, warm start", a),
        row("(a0) FovMpc with the seed's model (no lag, no turn)",
            report["a0_fov_mpc_seed_model"]),
        row("(b) CVXPY + Parameter (DPP), OSQP, warm start", b),
        row("(c) CVXPY rebuilt every step, reference-style loop, OSQP", c),
        row("(c2) CVXPY rebuilt every step, vectorised, OSQP", c2),
        row("(a) cold caches: each call right after a (b) call", cold["a_fov_mpc_osqp"]),
        row(
            "(b) cold caches: each call right after an (a) call",
            cold["b_cvxpy_parametrised_osqp_warm"],
        ),
        "",
        f"- The lag and turn model costs (a) / (a0) = {report['ratio_median_a_vs_a0']:.2f}x "
        "in median solve time.",
        f"- Speed-up of (a), medians: {report['speedup_median_a_vs_b']:.1f}x vs (b), "
        f"{report['speedup_median_a_vs_c']:.0f}x vs (c), "
        f"{report['speedup_median_a_vs_c2']:.0f}x vs (c2); "
        f"p99: {report['speedup_p99_a_vs_b']:.1f}x vs (b).",
        f"- Max first-command difference (a) vs (b): {difference_ab:.2e} m/s. Against a tight "
        f"interior-point solution (Clarabel, on the (c) steps): (a) {errors['a']:.1e}, "
        f"(b) {errors['b']:.1e}, (c) {errors['c']:.1e}, (c2) {errors['c2']:.1e} m/s: the "
        "difference is (b)'s, whose OSQP stops at the same tolerances without FovMpc's "
        f"re-solve after a failed polish. Fallbacks in (a): {a['fallbacks']}.",
        f"- Goals for (a): median <= {GOALS['median_ms']} ms {met['median_ms']}; "
        f"p99 <= {GOALS['p99_ms']} ms {met['p99_ms']}; "
        f">= {GOALS['speedup_vs_parametrised']:.0f}x vs (b) {met['speedup_vs_parametrised']}; "
        f">= {GOALS['speedup_vs_rebuilt']:.0f}x vs (c) {met['speedup_vs_rebuilt']}.",
        "",
    ]
    return "\n".join(lines)


def _load_average() -> float:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return float("nan")


def _cpu_count() -> int:
    import os

    return (
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 0)
    )


def _osqp_version() -> str:
    from importlib.metadata import version

    return version("osqp")


if __name__ == "__main__":
    main()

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
sees the tag with noise. It is generated once in closed loop, then replayed to each solver,
so warm starts see the slowly varying states of a real run.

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
from dataclasses import asdict
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from controllers.mpc import FovMpc, MpcConfig, camera_footprint_bound_m, vertical_fov_rad  # noqa: E402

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
VELOCITY_LAG_S = 0.15
"""Time constant of the drone's horizontal velocity response to a command."""
GOALS = {"median_ms": 0.3, "p99_ms": 1.0, "speedup_vs_parametrised": 15.0, "speedup_vs_rebuilt": 500.0}
OUTPUT_DIR = REPO_ROOT / "results" / "benchmarks"


def tracking_sequence(config: MpcConfig, steps: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """MPC inputs ``(x0, v_tag, u_prev, b)`` of a closed-loop tracking run, one per step."""
    rng = np.random.default_rng(seed)
    mpc = FovMpc(config)
    dt = config.dt_s
    rover_position = np.array([5.0, 5.0])
    drone_position = np.zeros(2)
    drone_velocity = np.zeros(2)
    command = np.zeros(2)
    smoothed_velocity = np.zeros(2)
    duration_s = steps * dt
    cases = []
    for step in range(steps):
        t = step * dt
        ramp = min(1.0, t / (0.4 * duration_s))
        speed = 0.5 + 7.5 * ramp * ramp * (3.0 - 2.0 * ramp)  # smoothstep 0.5 -> 8 m/s
        heading = 0.8 + 0.3 * math.sin(2.0 * math.pi * t / 50.0)
        rover_velocity = speed * np.array([math.cos(heading), math.sin(heading)])
        height = 8.0 - 7.4 * step / max(1, steps - 1)
        # Tag-relative measurement and an EMA-smoothed velocity estimate, as in the seed.
        measured = drone_position - rover_position + rng.normal(0.0, 0.03 + 0.01 * height, 2)
        smoothed_velocity = 0.15 * (rover_velocity + rng.normal(0.0, 0.3, 2)) + 0.85 * smoothed_velocity
        bound = camera_footprint_bound_m(height, HFOV_RAD, VFOV_RAD, heading)
        case = (measured, smoothed_velocity.copy(), command.copy(), bound)
        cases.append(case)
        command = mpc.solve(*case).command_mps.copy()
        drone_velocity += (command - drone_velocity) * (dt / VELOCITY_LAG_S) + rng.normal(0.0, 0.05, 2)
        drone_position = drone_position + drone_velocity * dt
        rover_position = rover_position + rover_velocity * dt
    return cases


def cvxpy_problem(config: MpcConfig) -> tuple[cp.Problem, dict[str, cp.Parameter], cp.Variable]:
    """The MPC QP in CVXPY, parametrised in ``x0``, ``v_tag``, ``u_prev`` and ``b`` (DPP)."""
    n, dt = config.horizon_steps, config.dt_s
    x0, v_tag, u_prev = cp.Parameter(2), cp.Parameter(2), cp.Parameter(2)
    bound = cp.Parameter(2, nonneg=True)
    problem, u = _cvxpy_transcription(config, n, dt, x0, v_tag, u_prev, bound)
    return problem, {"x0": x0, "v_tag": v_tag, "u_prev": u_prev, "bound": bound}, u


def _cvxpy_transcription(config: MpcConfig, n: int, dt: float, x0, v_tag, u_prev, bound) -> tuple[cp.Problem, cp.Variable]:
    u = cp.Variable((n, 2))
    x = cp.Variable((n + 1, 2))
    s = cp.Variable((n, 2), nonneg=True)
    ones = np.ones((n, 1))
    v_rows = ones @ cp.reshape(v_tag, (1, 2), order="C")
    b_rows = ones @ cp.reshape(bound, (1, 2), order="C")
    previous = cp.vstack([cp.reshape(u_prev, (1, 2), order="C"), u[:-1]])
    cost = (
        config.position_weight * cp.sum_squares(x[1:])
        + config.effort_weight * cp.sum_squares(u - v_rows)
        + config.rate_weight * cp.sum_squares(u - previous)
        + config.slack_weight * cp.sum(s)
    )
    constraints = [
        x[0] == x0,
        x[1:] == x[:-1] + dt * (u - v_rows),
        cp.abs(u) <= config.max_speed_mps,
        x[1:] <= b_rows + s,
        x[1:] >= -b_rows - s,
    ]
    return cp.Problem(cp.Minimize(cost), constraints), u


def osqp_options(config: MpcConfig) -> dict[str, object]:
    return {
        "eps_abs": config.eps_abs,
        "eps_rel": config.eps_rel,
        "max_iter": config.max_iter,
        "polishing": config.polishing,
        "check_termination": config.check_termination_every,
    }


def time_fov_mpc(config: MpcConfig, cases) -> tuple[np.ndarray, np.ndarray, int]:
    mpc = FovMpc(config)
    mpc.solve(*cases[0])  # same warm-up as the CVXPY variant gets
    times, commands = np.empty(len(cases)), np.empty((len(cases), 2))
    for i, case in enumerate(tqdm(cases, desc="(a) FovMpc", leave=False)):
        start = time.perf_counter()
        step = mpc.solve(*case)
        times[i] = time.perf_counter() - start
        commands[i] = step.command_mps
    return times, commands, mpc.fallback_count


def time_parametrised_cvxpy(config: MpcConfig, cases) -> tuple[np.ndarray, np.ndarray]:
    problem, parameters, u = cvxpy_problem(config)
    options = osqp_options(config)

    def solve(case) -> np.ndarray:
        for name, value in zip(("x0", "v_tag", "u_prev", "bound"), case):
            parameters[name].value = value
        problem.solve(solver=cp.OSQP, warm_start=True, **options)
        if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return np.clip(case[2], -config.max_speed_mps, config.max_speed_mps)
        return np.clip(u.value[0], -config.max_speed_mps, config.max_speed_mps)

    solve(cases[0])  # compiles the DPP problem once
    times, commands = np.empty(len(cases)), np.empty((len(cases), 2))
    for i, case in enumerate(tqdm(cases, desc="(b) CVXPY parametrised", leave=False)):
        start = time.perf_counter()
        commands[i] = solve(case)
        times[i] = time.perf_counter() - start
    return times, commands


def time_rebuilt_cvxpy(config: MpcConfig, cases) -> tuple[np.ndarray, np.ndarray]:
    options = osqp_options(config)
    n, dt = config.horizon_steps, config.dt_s
    times, commands = np.empty(len(cases)), np.empty((len(cases), 2))
    for i, (x0, v_tag, u_prev, bound) in enumerate(tqdm(cases, desc="(c) CVXPY rebuilt", leave=False)):
        start = time.perf_counter()
        problem, u = _cvxpy_transcription(config, n, dt, x0, v_tag, u_prev, bound)
        problem.solve(solver=cp.OSQP, **options)
        commands[i] = np.clip(u.value[0], -config.max_speed_mps, config.max_speed_mps)
        times[i] = time.perf_counter() - start
    return times, commands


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
        bound = case[3]
        footprint += bool((np.abs(step.predicted_relative_positions_m[1:]) >= bound - 1e-6).any())
        speed += bool((np.abs(step.planned_commands_mps) >= config.max_speed_mps - 1e-6).any())
    return {"footprint_bound_active_fraction": footprint / len(cases), "speed_bound_active_fraction": speed / len(cases)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="closed-loop steps timed for (a) and (b)")
    parser.add_argument("--rebuild-samples", type=int, default=50, help="steps timed for (c)")
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--output-dir", type=Path, default=OUTPUT_DIR)
    args = parser.parse_args()

    config = MpcConfig()
    cases = tracking_sequence(config, args.steps, args.seed)
    times_a, commands_a, fallbacks = time_fov_mpc(config, cases)
    times_b, commands_b = time_parametrised_cvxpy(config, cases)
    rebuild_index = np.linspace(0, len(cases) - 1, args.rebuild_samples).round().astype(int)
    times_c, commands_c = time_rebuilt_cvxpy(config, [cases[i] for i in rebuild_index])

    a, b, c = summary_ms(times_a), summary_ms(times_b), summary_ms(times_c)
    speedup_b = b["median_ms"] / a["median_ms"]
    speedup_c = c["median_ms"] / a["median_ms"]
    goals_met = {
        "median_ms": a["median_ms"] <= GOALS["median_ms"],
        "p99_ms": a["p99_ms"] <= GOALS["p99_ms"],
        "speedup_vs_parametrised": speedup_b >= GOALS["speedup_vs_parametrised"],
        "speedup_vs_rebuilt": speedup_c >= GOALS["speedup_vs_rebuilt"],
    }
    report = {
        "description": "Per-step MPC solve time on a replayed closed-loop tracking sequence (N=20, dt=0.05 s)",
        "config": asdict(config),
        "steps": args.steps,
        "seed": args.seed,
        "a_fov_mpc_osqp": {**a, "fallbacks": fallbacks},
        "b_cvxpy_parametrised_osqp_warm": b,
        "c_cvxpy_rebuilt_osqp": c,
        "speedup_median_a_vs_b": speedup_b,
        "speedup_median_a_vs_c": speedup_c,
        "speedup_p99_a_vs_b": b["p99_ms"] / a["p99_ms"],
        "max_first_command_difference_a_vs_b_mps": float(np.abs(commands_a - commands_b).max()),
        "max_first_command_difference_a_vs_c_mps": float(np.abs(commands_a[rebuild_index] - commands_c).max()),
        "constraint_activity": constraint_activity(config, cases),
        "goals": GOALS,
        "goals_met": goals_met,
        "environment": {
            "python": platform.python_version(),
            "machine": platform.machine(),
            "processor": platform.processor() or "unknown",
            "cpu_count": _cpu_count(),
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
    a, b, c = report["a_fov_mpc_osqp"], report["b_cvxpy_parametrised_osqp_warm"], report["c_cvxpy_rebuilt_osqp"]
    met = report["goals_met"]
    tick = {True: "met", False: "NOT met"}
    activity = report["constraint_activity"]
    lines = [
        "# MPC solve time (N = 20, dt = 0.05 s)",
        "",
        f"Replayed closed-loop tracking sequence, {report['steps']} steps, seed {report['seed']}; "
        f"footprint bound active on {100 * activity['footprint_bound_active_fraction']:.0f} % of the steps, "
        f"speed bound on {100 * activity['speed_bound_active_fraction']:.0f} %. "
        f"Python {report['environment']['python']}, OSQP {report['environment']['osqp']}, "
        f"CVXPY {report['environment']['cvxpy']}, {report['environment']['cpu_count']} CPUs.",
        "",
        "| solver | samples | median (ms) | p99 (ms) | max (ms) |",
        "|---|---:|---:|---:|---:|",
        f"| (a) FovMpc, OSQP direct, warm start | {a['samples']} | {a['median_ms']:.3f} | {a['p99_ms']:.3f} | {a['max_ms']:.3f} |",
        f"| (b) CVXPY + Parameter, OSQP, warm start | {b['samples']} | {b['median_ms']:.3f} | {b['p99_ms']:.3f} | {b['max_ms']:.3f} |",
        f"| (c) CVXPY rebuilt every step, OSQP | {c['samples']} | {c['median_ms']:.3f} | {c['p99_ms']:.3f} | {c['max_ms']:.3f} |",
        "",
        f"- Speed-up of (a), medians: {report['speedup_median_a_vs_b']:.1f}x vs (b), "
        f"{report['speedup_median_a_vs_c']:.0f}x vs (c).",
        f"- Max first-command difference: {report['max_first_command_difference_a_vs_b_mps']:.2e} m/s (a vs b), "
        f"{report['max_first_command_difference_a_vs_c_mps']:.2e} m/s (a vs c). Fallbacks in (a): {a['fallbacks']}.",
        f"- Goals: median <= {GOALS['median_ms']} ms {tick[met['median_ms']]}; "
        f"p99 <= {GOALS['p99_ms']} ms {tick[met['p99_ms']]}; "
        f">= {GOALS['speedup_vs_parametrised']:.0f}x vs (b) {tick[met['speedup_vs_parametrised']]}; "
        f">= {GOALS['speedup_vs_rebuilt']:.0f}x vs (c) {tick[met['speedup_vs_rebuilt']]}.",
        "",
    ]
    return "\n".join(lines)


def _cpu_count() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 0)


def _osqp_version() -> str:
    from importlib.metadata import version

    return version("osqp")


if __name__ == "__main__":
    main()

"""Environment throughput: steps per second and real-time factor, one process, one core.

Measures ``MovingPadLanding-v0`` with ``state`` and ``sensors`` (geometric tags)
observations, side by side: the modes are interleaved in rounds so that machine noise
hits both alike, and the median over rounds is reported. Each round flies a fixed,
smooth setpoint sequence (chase the rover, descend, wander) from airborne starts plus the
reference ground start, resetting on termination (reset cost included).

In the same rounds (``sensors`` observations): the native vector env
(``gym.make_vec(..., vectorization_mode="vector_entry_point")``) at N = 1, 4, 16 and 64
episodes (env steps per second on the one core, all episodes counted), and the
PyBullet-only ceiling of the same scene: the world of one episode (drone, rover, ground)
driven by the calls the simulation makes in its costliest phase, the approach 1 m above
the moving pad, with the autopilot, sensors and task replaced by constants (per physics
step: read the drone's pose and velocity, apply a force and a torque, move the rover,
step; per control step: place the rover and read the drone's state).

Run:  python benchmarks/env_throughput.py [--steps 3000] [--rounds 5]
Writes results/benchmarks/env_throughput.{json,md}.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
from _common import (  # noqa: E402
    add_out_argument,
    machine_facts,
    markdown_table,
    pin_to_one_core,
    write_results,
)

import uav_land_env  # noqa: E402,F401

GOAL_RTF = 60.0
REFERENCE_RTF = 19.0  # best PyBullet drone env measured on this machine (issue 2)


def setpoint(step: int) -> np.ndarray:
    """A smooth, deterministic setpoint sequence exercising every axis."""
    t = step * 0.05
    return np.array(
        [1.5 * math.sin(0.3 * t), 1.5 * math.cos(0.2 * t), 0.8 * math.sin(0.5 * t),
         0.3 * math.sin(0.1 * t)], dtype=np.float32
    )


def run_round(env: gym.Env, steps: int, seed: int) -> float:
    env.reset(seed=seed)
    start = time.perf_counter()
    for step in range(steps):
        _, _, terminated, truncated, _ = env.step(setpoint(step))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def run_vector_round(envs, steps: int, seed: int) -> float:
    """Env steps per second of a vector env over ``steps`` env steps (all episodes)."""
    n = envs.num_envs
    envs.reset(seed=seed)
    start = time.perf_counter()
    for step in range(max(steps // n, 1)):
        envs.step(np.tile(setpoint(step), (n, 1)))
    return max(steps // n, 1) * n / (time.perf_counter() - start)


def pybullet_ceiling_round(steps: int) -> float:
    """Env steps per second of the PyBullet calls alone (module docstring)."""
    import pybullet as p

    from uav_land_env.config import load_config
    from uav_land_env.sim.simulation import Simulation

    config = load_config("seed_straight")
    sim = Simulation(config)
    world = sim.world
    # The drone 1 m above the pad, drifting with it (zero gravity, no force).
    pad_height = sim.geometry.landing_height_m + config.airframe.leg_length_m
    world.reset((5.0, 5.0, pad_height + 1.0), (0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0),
                (5.0, 5.0), 0.0, (1.0, 0.0), 0.0)
    zero = (0.0, 0.0, 0.0)
    get_pose, get_vel = world.get_drone_pose, world.get_drone_velocity
    apply_force, apply_torque = world._apply_force, world._apply_torque
    step_simulation, set_rover = world.step_simulation, world.set_rover
    substeps, dt = sim.substeps, sim.physics_dt_s
    x = 5.0
    start = time.perf_counter()
    for _ in range(steps):
        for _ in range(substeps):
            pos, _ = get_pose()
            get_vel()
            apply_force(zero, pos, p.WORLD_FRAME)
            apply_torque(zero, p.WORLD_FRAME)
            x += dt
            set_rover((x, 5.0), 0.0, (1.0, 0.0), 0.0)
            step_simulation()
        set_rover((x, 5.0), 0.0, (1.0, 0.0), 0.0)
        get_pose()
        get_vel()
    rate = steps / (time.perf_counter() - start)
    sim.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps per round")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds per mode")
    add_out_argument(parser)
    args = parser.parse_args()
    if args.steps < 1 or args.rounds < 1:
        parser.error("--steps and --rounds must be positive")
    core = pin_to_one_core()
    configs = {
        "state": dict(obs_mode="state"),
        "sensors (geometric tags)": dict(obs_mode="sensors", tag_source="geometric"),
    }
    scenarios = [("random", {"task.start": "airborne"}), ("seed_straight", {})]
    envs = {
        (name, scenario): gym.make("MovingPadLanding-v0", scenario=scenario, overrides=ovr,
                                   **kwargs)
        for name, kwargs in configs.items() for scenario, ovr in scenarios
    }
    control_hz = next(iter(envs.values())).unwrapped.config.sim.control_hz
    vector_sizes = (1, 4, 16, 64)
    vectors = {n: gym.make_vec("MovingPadLanding-v0", num_envs=n,
                               vectorization_mode="vector_entry_point", scenario="random",
                               overrides={"task.start": "airborne"}, obs_mode="sensors")
               for n in vector_sizes}
    for env in envs.values():  # warm-up: imports, caches
        run_round(env, 200, seed=0)
    for venv in vectors.values():
        run_vector_round(venv, 200, seed=0)
    pybullet_ceiling_round(50)
    rates: dict[str, list[float]] = {name: [] for name in configs}
    vector_rates: dict[int, list[float]] = {n: [] for n in vector_sizes}
    ceiling_rates: list[float] = []
    # The single env on the vector envs' scenario, for their ratio.
    single_airborne: list[float] = []
    for round_index in tqdm(range(args.rounds), desc="rounds"):
        for (name, scenario), env in envs.items():
            rates[name].append(run_round(env, args.steps // 2, seed=round_index))
            if scenario == "random" and name.startswith("sensors"):
                single_airborne.append(rates[name][-1])
        for n, venv in vectors.items():
            vector_rates[n].append(run_vector_round(venv, args.steps, seed=round_index))
        ceiling_rates.append(pybullet_ceiling_round(args.steps))
    for env in envs.values():
        env.close()
    for venv in vectors.values():
        venv.close()

    results = {}
    rows = []
    for name, values in rates.items():
        median = statistics.median(values)
        rtf = median / control_hz
        results[name] = {
            "steps_per_s_median": median,
            "steps_per_s_all": values,
            "real_time_factor": rtf,
            "goal_real_time_factor": GOAL_RTF,
            "meets_goal": rtf >= GOAL_RTF,
        }
        rows.append([name, f"{median:,.0f}", f"{rtf:.0f}x", f"{rtf / REFERENCE_RTF:.1f}x",
                     "yes" if rtf >= GOAL_RTF else "no"])
    single = statistics.median(single_airborne)
    ceiling = statistics.median(ceiling_rates)
    vector_results = {}
    vector_rows = [["single env (`gym.make`)", f"{single:,.0f}", "1.00x",
                    f"{single / ceiling:.2f}"]]
    for n, values in vector_rates.items():
        median = statistics.median(values)
        vector_results[str(n)] = {"steps_per_s_median": median, "steps_per_s_all": values,
                                  "vs_single_env": median / single,
                                  "vs_pybullet_ceiling": median / ceiling}
        vector_rows.append([f"vector env, N = {n}", f"{median:,.0f}", f"{median / single:.2f}x",
                            f"{median / ceiling:.2f}"])
    vector_rows.append(["PyBullet calls alone (ceiling)", f"{ceiling:,.0f}",
                        f"{ceiling / single:.2f}x", "1.00"])
    payload = {
        "benchmark": "env_throughput",
        "single_env_airborne_random_steps_per_s_median": single,
        "vector_env": vector_results,
        "pybullet_ceiling_steps_per_s_median": ceiling,
        "pybullet_ceiling_steps_per_s_all": ceiling_rates,
        "control_hz": control_hz,
        "physics_hz": 240,
        "steps_per_round": args.steps,
        "rounds": args.rounds,
        "pinned_core": core,
        "machine": machine_facts(),
        "results": results,
    }
    table = (
        "# Environment throughput (one process, one core)\n\n"
        + markdown_table(
            ["observations", "env steps/s (median)", "real-time factor",
             f"vs {REFERENCE_RTF:.0f}x PyBullet drone baseline", f"goal {GOAL_RTF:.0f}x met"],
            rows,
        )
        + "\n## The native vector env and the PyBullet ceiling (`sensors`, `random` from "
        "airborne starts, one core)\n\n"
        + markdown_table(["env", "env steps/s (median)", "vs single env",
                          "share of the PyBullet-only ceiling"], vector_rows)
        + f"\n`python benchmarks/env_throughput.py --steps {args.steps} --rounds {args.rounds}`"
        f"; {args.rounds} interleaved rounds, median; 240 Hz physics, {control_hz:g} Hz control,"
        " resets included. Vector env: all N episodes' steps counted, on the same one core.\n"
    )
    json_path, md_path = write_results("env_throughput", payload, table, args.out)
    print(table)
    print(f"wrote {json_path} and {md_path}")


if __name__ == "__main__":
    main()

"""Landing envelope of the reference policy on circles: offset and landings vs speed.

Flies the reference policy on the ``circle`` scenario (geometric tag source) at several
rover speeds and radii, seeds ``--first-seed`` onwards, and on ``seed_straight`` and
``stop_and_go`` as regression checks. Per episode it records the outcome, the touchdown
error and the settled offset of the drone from the landing point: the median, over the
steps spent at the touchdown gate (height above the pad below ``GATE_HEIGHT_M``), of the
simulator's horizontal drone-to-landing-point distance and of its component toward the
outside of the turn. The simulator truth is read by this script only, for scoring; the
policy sees the ``sensors`` observation as always.

Run:  python benchmarks/circle_envelope.py [--episodes 6] [--speeds 1.5,2.5,3.5,4]
      [--radii 8,12] [--variant new|model|old] [--no-regression]
Prints a markdown table; ``--json PATH`` also writes the per-episode records.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import uav_land_env  # noqa: E402,F401  (registers MovingPadLanding-v0)
from controllers import ReferencePolicy  # noqa: E402
from controllers.reference_policy import ReferencePolicyConfig  # noqa: E402

GATE_HEIGHT_M = 0.5
"""Steps with the body this high above the pad or lower count toward the settled offset."""


def policy_config(variant: str, velocity_lag_s: float | None = None) -> ReferencePolicyConfig:
    """The reference policy's default, the pad-motion model (``new``), or the seed's
    constant-velocity model (``old``, ``ReferencePolicyConfig.constant_velocity_model()``).
    ``model`` is the new model with the touchdown gate on position alone.

    ``velocity_lag_s`` replaces the new model's lag (for sensitivity runs).
    """
    config = ReferencePolicyConfig()
    if variant in ("new", "model"):
        if velocity_lag_s is not None:
            config = replace(config, mpc=replace(config.mpc, velocity_lag_s=velocity_lag_s))
        if variant == "model":
            config = replace(config, touchdown_velocity_gate=False)
        return config
    if variant == "old":
        return ReferencePolicyConfig.constant_velocity_model()
    raise ValueError(f"variant must be 'new', 'model' or 'old', got {variant!r}")


def fly(env: gym.Env, policy: ReferencePolicy, seed: int) -> dict[str, Any]:
    """One episode; the outcome, touchdown error, settled offsets and compute per step."""
    sim = env.unwrapped._sim
    obs, info = env.reset(seed=seed)
    distances, outward, compute = [], [], []
    first = True
    while True:
        start = time.perf_counter()
        action, _ = policy.predict(obs, episode_start=first)
        compute.append(time.perf_counter() - start)
        first = False
        obs, _, terminated, truncated, info = env.step(action)
        telemetry = policy.pilots[0].telemetry
        height = telemetry.get("height_above_pad_m")
        if telemetry.get("phase") in ("descend", "touchdown") and height is not None \
                and height <= GATE_HEIGHT_M:
            dx, dy = sim.pad_offset_xy(sim.drone_position_m)
            distances.append(math.hypot(dx, dy))
            # Pad axes: x forward, y left. A counter-clockwise turn has its centre on the
            # left, so the outside is -y (and +y for a clockwise one).
            # On a straight line (yaw rate 0) the left side counts as the outside.
            outward.append(-dy if sim.rover.yaw_rate_radps >= 0.0 else dy)
        if terminated or truncated:
            break
    return {
        "seed": seed,
        "outcome": info.get("outcome", "truncated"),
        "touchdown_error_m": info.get("touchdown_error_m"),
        "gate_offset_m": float(np.median(distances)) if distances else None,
        "gate_outward_m": float(np.median(outward)) if outward else None,
        "gate_steps": len(distances),
        "compute_ms_median": 1e3 * float(np.median(compute)),
    }


def summarise(label: str, records: list[dict[str, Any]]) -> str:
    landed = [r for r in records if r["outcome"] == "landed"]
    errors = [r["touchdown_error_m"] for r in landed]
    offsets = [r["gate_offset_m"] for r in records if r["gate_offset_m"] is not None]
    outward = [r["gate_outward_m"] for r in records if r["gate_outward_m"] is not None]

    def cm(values: list[float]) -> str:
        return f"{100 * float(np.median(values)):.1f}" if values else "-"

    outcomes = ",".join(sorted({r["outcome"] for r in records} - {"landed"})) or "-"
    return (f"| {label} | {len(landed)}/{len(records)} | {cm(errors)} | {cm(offsets)} | "
            f"{cm(outward)} | {outcomes} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--first-seed", type=int, default=5000)
    parser.add_argument("--speeds", default="1.5,2.5,3.5,4")
    parser.add_argument("--radii", default="8,12")
    parser.add_argument("--variant", default="new", choices=["new", "model", "old"])
    parser.add_argument("--velocity-lag", type=float, default=None,
                        help="override MpcConfig.velocity_lag_s of the new variant")
    parser.add_argument("--no-regression", action="store_true",
                        help="skip the seed_straight and stop_and_go runs")
    parser.add_argument("--only-regression", action="store_true")
    parser.add_argument("--json", default=None, help="write the per-episode records here")
    args = parser.parse_args()
    config = policy_config(args.variant, args.velocity_lag)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    settings: list[tuple[str, str, dict[str, float]]] = []
    if not args.only_regression:
        for radius in (float(r) for r in args.radii.split(",")):
            for speed in (float(s) for s in args.speeds.split(",")):
                label = f"circle {speed:g} m/s r {radius:g} m ({speed * speed / radius:.2f} m/s2)"
                settings.append((label, "circle", {"rover.speed_mps": speed,
                                                   "rover.circle_radius_m": radius}))
    if not args.no_regression:
        settings += [("seed_straight", "seed_straight", {}), ("stop_and_go", "stop_and_go", {})]
    lines = [f"variant {args.variant}, seeds {seeds.start}-{seeds.stop - 1}", "",
             "| setting | landed | touchdown err median (cm) | gate offset median (cm) | "
             "outward median (cm) | other outcomes |", "|---|---|---|---|---|---|"]
    all_records = {}
    for label, scenario, overrides in settings:
        env = gym.make("MovingPadLanding-v0", scenario=scenario, tag_source="geometric",
                       overrides=overrides)
        policy = ReferencePolicy.for_env(env, config, record_telemetry=False)
        records = [fly(env, policy, seed) for seed in seeds]
        env.close()
        all_records[label] = records
        lines.append(summarise(label, records))
        print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"variant": args.variant, "records": all_records}, handle, indent=1)


if __name__ == "__main__":
    main()

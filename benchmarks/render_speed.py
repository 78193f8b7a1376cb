"""Chase-view render cost: the numpy ground against TinyRenderer rasterising the ground.

Both are timed side by side in one process on the same scenes (a ``seed_straight``
episode flown by the reference policy, a frame every 10 steps), alternating, so machine
noise hits both alike. ``rasterised`` is what ``render()`` did before: one
``getCameraImage`` of every body, the 2 km ground box included.

Run:  python benchmarks/render_speed.py [--frames 40]
Writes results/benchmarks/render_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import RESULTS_DIR, machine_facts  # noqa: E402

import uav_land_env  # noqa: E402,F401
from controllers import ReferencePolicy  # noqa: E402
from uav_land_env import chase_view  # noqa: E402


def rasterised_frame(env: gym.Env) -> np.ndarray:
    """The chase frame of this step with TinyRenderer drawing the ground too."""
    inner = env.unwrapped
    return chase_view.rasterised_chase_frame(inner._sim.world.client, *inner._chase_camera())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    env = gym.make("MovingPadLanding-v0", scenario="seed_straight", render_mode="rgb_array")
    policy = ReferencePolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    times = {"rasterised": [], "numpy_ground": []}
    step, start = 0, True
    while len(times["numpy_ground"]) < args.frames:
        action, _ = policy.predict(obs, episode_start=start)
        start = False
        obs, _, terminated, truncated, _ = env.step(action)
        step += 1
        if terminated or truncated:
            obs, _ = env.reset(seed=step)
            start = True
        if step % 10:
            continue
        for name, render in (("rasterised", lambda: rasterised_frame(env)),
                             ("numpy_ground", env.render)):
            t0 = time.perf_counter()
            render()
            times[name].append(time.perf_counter() - t0)
    env.close()
    medians = {k: 1000 * statistics.median(v) for k, v in times.items()}
    ratio = medians["rasterised"] / medians["numpy_ground"]
    facts = machine_facts()
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    payload = {"command": f"python benchmarks/render_speed.py --frames {args.frames}",
               "frames": args.frames, "median_ms": medians, "speedup": ratio,
               "machine": facts}
    (RESULTS_DIR / "render_speed.json").write_text(json.dumps(payload, indent=2) + "\n")
    table = (
        "# render_speed\n\n"
        f"`python benchmarks/render_speed.py --frames {args.frames}`: one 640x480 chase "
        "frame, median over the frames, both ways alternated in one process.\n\n"
        "| chase view | median per frame (ms) |\n|---|---|\n"
        f"| TinyRenderer draws the ground (before) | {medians['rasterised']:.1f} |\n"
        f"| numpy ground, TinyRenderer the vehicles (`render()`) | "
        f"{medians['numpy_ground']:.1f} |\n\n"
        f"`render()` is {ratio:.1f}x faster. Absolute times depend on the machine "
        f"({facts['cpu_count']} cores, commit {facts['commit']}); the ratio is the figure.\n")
    (RESULTS_DIR / "render_speed.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()

"""Camera perception speed: render + detect + PnP per frame, and whole env steps.

Side by side in one run, on the same views: the homography renderer and PyBullet's
TinyRenderer (the reference path), each followed by the real detector and PnP; then
``MovingPadLanding-v0`` with ``tag_source="render"`` stepped by the reference policy
through whole landings, with either renderer (env step time only, the policy excluded).

Run:  python benchmarks/perception_speed.py [--frames 300] [--episodes 3]
Writes results/benchmarks/perception_speed.{json,md}.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.dirname(__file__))
from _common import machine_facts, markdown_table, pin_to_one_core, write_results  # noqa: E402

import uav_land_env  # noqa: E402,F401
from controllers import ReferencePolicy  # noqa: E402
from uav_land_env.sensors.calibration import (  # noqa: E402
    PAD_TOP_M,
    ROOF_HEIGHT_M,
    ROOF_SIZE_M,
)
from uav_land_env.sensors.camera import CameraConfig  # noqa: E402
from uav_land_env.sensors.detector import BundleDetector  # noqa: E402
from uav_land_env.sensors.renderer import HomographyRenderer, PyBulletCameraRenderer  # noqa: E402
from uav_land_env.sensors.tag_bundle import TagBundleConfig  # noqa: E402
from uav_land_env.sim.airframe import AirframeConfig  # noqa: E402
from uav_land_env.sim.world import RoverGeometry, World  # noqa: E402

GOAL_FRAME_MS = 5.0
GOAL_RTF = 8.0
GOAL_SPEEDUP = 10.0


def landing_views(frames: int, seed: int = 0):
    """Camera poses of a descent over the pad: 10 m to 0.3 m, small offsets and tilts."""
    rng = np.random.default_rng(seed)
    camera = CameraConfig()
    views = []
    for height in np.geomspace(10.0, 0.3, frames):
        roll, pitch = rng.uniform(-0.1, 0.1, 2)
        yaw = rng.uniform(-math.pi, math.pi)
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        R_world_body = (np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
                        @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
                        @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]]))
        offset = rng.uniform(-0.2, 0.2, 2) * height
        body = np.array([offset[0], offset[1], PAD_TOP_M + height + 0.1])
        views.append(camera.camera_pose_world(body, R_world_body))
    return views


def time_frames(render, detector, views) -> tuple[list[float], int]:
    times, detected = [], 0
    for position, R_world_camera in views:
        start = time.perf_counter()
        image = render(position, R_world_camera)
        block = detector.measure(0.0, image, position, R_world_camera @ CameraConfig()
                                 .R_body_camera.T)
        times.append(1000.0 * (time.perf_counter() - start))
        detected += int(block["tag_visible"][0] > 0.5)
    return times, detected


def env_steps_per_second(renderer: str, episodes: int) -> tuple[float, int]:
    env = gym.make("MovingPadLanding-v0", tag_source="render",
                   overrides={"perception.renderer": renderer})
    policy = ReferencePolicy.for_env(env)
    step_s, steps, landed = 0.0, 0, 0
    for seed in tqdm(range(episodes), desc=f"env ({renderer})", leave=False):
        obs, _ = env.reset(seed=seed)
        start_flag = True
        while True:
            action, _ = policy.predict(obs, episode_start=start_flag)
            start_flag = False
            t0 = time.perf_counter()
            obs, _, terminated, truncated, info = env.step(action)
            step_s += time.perf_counter() - t0
            steps += 1
            if terminated or truncated:
                landed += info.get("outcome") == "landed"
                break
    env.close()
    return steps / step_s, landed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="views per renderer")
    parser.add_argument("--episodes", type=int, default=3, help="landings per renderer")
    args = parser.parse_args()
    if args.frames < 10 or args.episodes < 1:
        parser.error("--frames must be >= 10 and --episodes >= 1")
    core = pin_to_one_core()
    camera, bundle = CameraConfig(), TagBundleConfig()
    views = landing_views(args.frames)
    homography = HomographyRenderer(camera, bundle, ROOF_SIZE_M, ROOF_HEIGHT_M, 0)
    world = World(AirframeConfig(), RoverGeometry(ROOF_SIZE_M, ROOF_HEIGHT_M, (1.1, 0.6)),
                  1 / 240)
    world.set_rover((0.0, 0.0), 0.0, (0.0, 0.0), 0.0)
    world.client.resetBasePositionAndOrientation(world.drone_id, (50, 50, 5), (0, 0, 0, 1))
    tiny = PyBulletCameraRenderer(camera, world.client_id)
    detector = BundleDetector(camera, bundle)
    # Interleave in blocks so that machine noise hits both paths alike.
    frame_ms = {"homography": [], "tinyrenderer": []}
    found = {"homography": 0, "tinyrenderer": 0}
    block = max(1, len(views) // 10)
    for start in tqdm(range(0, len(views), block), desc="frames"):
        chunk = views[start:start + block]
        t, n = time_frames(lambda p, r: homography.render(p, r, (0.0, 0.0), 0.0), detector,
                           chunk)
        frame_ms["homography"] += t
        found["homography"] += n
        t, n = time_frames(tiny.render, detector, chunk)
        frame_ms["tinyrenderer"] += t
        found["tinyrenderer"] += n
    world.close()
    control_hz = 20.0
    env_rate = {}
    landed = {}
    for renderer in ("homography", "pybullet"):
        env_rate[renderer], landed[renderer] = env_steps_per_second(renderer, args.episodes)

    median = {k: statistics.median(v) for k, v in frame_ms.items()}
    p95 = {k: float(np.percentile(v, 95)) for k, v in frame_ms.items()}
    speedup = median["tinyrenderer"] / median["homography"]
    rtf = {k: v / control_hz for k, v in env_rate.items()}
    results = {
        "frame_ms_median": median, "frame_ms_p95": p95, "frames_detected": found,
        "frames": len(views), "speedup_frame_median": speedup,
        "env_steps_per_s": env_rate, "env_real_time_factor": rtf, "env_episodes_landed": landed,
        "goals": {
            "frame_ms": median["homography"] <= GOAL_FRAME_MS,
            "env_real_time_factor": rtf["homography"] >= GOAL_RTF,
            "speedup_vs_tinyrenderer": speedup >= GOAL_SPEEDUP,
        },
    }
    rows = [
        ["homography + detector + PnP", f"{median['homography']:.2f}",
         f"{p95['homography']:.2f}", f"{found['homography']}/{len(views)}",
         f"{env_rate['homography']:.0f}", f"{rtf['homography']:.1f}x",
         f"{landed['homography']}/{args.episodes}"],
        ["TinyRenderer + detector + PnP", f"{median['tinyrenderer']:.2f}",
         f"{p95['tinyrenderer']:.2f}", f"{found['tinyrenderer']}/{len(views)}",
         f"{env_rate['pybullet']:.0f}", f"{rtf['pybullet']:.1f}x",
         f"{landed['pybullet']}/{args.episodes}"],
    ]
    goals = results["goals"]
    table = (
        "# Camera perception speed (640x480, one core)\n\n"
        + markdown_table(["path", "frame median (ms)", "frame p95 (ms)", "views detected",
                          "env steps/s", "real-time factor", "landed"], rows)
        + f"\nSpeed-up of the homography path per frame: {speedup:.1f}x. Goals: frame <= "
        f"{GOAL_FRAME_MS:g} ms {'met' if goals['frame_ms'] else 'NOT met'}; env >= "
        f"{GOAL_RTF:g}x real time {'met' if goals['env_real_time_factor'] else 'NOT met'}; "
        f">= {GOAL_SPEEDUP:g}x faster than TinyRenderer "
        f"{'met' if goals['speedup_vs_tinyrenderer'] else 'NOT met'}.\n\n"
        f"`python benchmarks/perception_speed.py --frames {args.frames} --episodes "
        f"{args.episodes}`; frames: {len(views)} views of a descent from 10 m to 0.3 m; env: "
        "reference-policy landings on seed_straight with tag_source='render', env.step time "
        "only.\n"
    )
    write_results("perception_speed", {"benchmark": "perception_speed", "pinned_core": core,
                                       "machine": machine_facts(), "results": results}, table)
    print(table)


if __name__ == "__main__":
    main()

"""One episode of a policy as an MP4: onboard camera beside the chase view.

Each frame holds, side by side at ``height_px`` (480 by default):

* the onboard camera image (``obs_mode="rgb"``) with the bundle tags the detector finds
  outlined and labelled (``cv2.aruco.drawDetectedMarkers``) and, when the policy got a
  fresh tag fix, the reported pixel centre as a red cross;
* the chase view (``env.render()``, PyBullet's TinyRenderer: about 40 ms a frame, so
  ``chase_every`` can reuse one for several frames);
* a text overlay: time, phase, altitude, height above the pad, horizontal error (true
  and as the policy estimates it), the tag's state, and the outcome at the end (the last
  frame is held for ``end_hold_s``).

Frames are sampled in simulated time at ``fps`` (20 = one per control step at 20 Hz),
so the video plays in real time whatever ``fps`` is. Example::

    from baselines.video import record_video
    record_video("seed_straight", seed=0, out_path="results/videos/seed_straight.mp4")

Command line: ``uav-land video --scenario seed_straight --seed 0 --out PATH.mp4``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from tqdm import tqdm

from baselines.arguments import PPO_TRUST_NOTE, check_output_file
from baselines.episode_log import (
    EpisodeLog,
    add_episode_arguments,
    check_max_steps,
    check_seed,
    episode_arguments,
    run_logged_episode,
)
from baselines.mp4_writer import Mp4Writer
from uav_land_env.sensors.detector import BundleDetector, DetectorConfig

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_WHITE = (255, 255, 255)
_GREEN_BGR = (60, 200, 60)
_RED_BGR = (40, 40, 230)


@dataclass(frozen=True)
class VideoSummary:
    """What :func:`write_episode_video` wrote."""

    path: Path
    frames: int
    width_px: int
    height_px: int
    fps: int
    log: EpisodeLog


def _check_int(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
        low <= value <= high
    ):
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def _make_detector(config: Any) -> BundleDetector:
    """The env's detector (``CameraSensor``'s rule: undistort with the rendered lens)."""
    detector_config = config.detector
    effects = config.camera_effects
    if effects.has_distortion and detector_config.radial_distortion is None:
        detector_config = DetectorConfig(
            **{**detector_config.__dict__, "radial_distortion": (effects.k1, effects.k2)}
        )
    return BundleDetector(config.camera, config.bundle, detector_config)


def _resize_to_height(image: np.ndarray, height_px: int) -> np.ndarray:
    if image.shape[0] == height_px:
        return image
    width_px = round(image.shape[1] * height_px / image.shape[0])
    return cv2.resize(image, (width_px, height_px), interpolation=cv2.INTER_AREA)


def _text_block(image: np.ndarray, lines: list[str], origin: tuple[int, int],
                scale: float, colour: tuple[int, int, int] = _WHITE) -> None:
    """Lines of text on a dark translucent box (readable on any background)."""
    thickness = 1 if scale < 0.8 else 2
    sizes = [cv2.getTextSize(line, _FONT, scale, thickness)[0] for line in lines]
    line_px = max(h for _, h in sizes) + int(10 * scale)
    x0, y0 = origin
    box_w = max(w for w, _ in sizes) + 12
    box_h = line_px * len(lines) + 8
    region = image[y0:y0 + box_h, x0:x0 + box_w]
    region[:] = (0.35 * region).astype(np.uint8)
    for k, line in enumerate(lines):
        baseline_y = y0 + 4 + line_px * (k + 1) - int(4 * scale)
        cv2.putText(image, line, (x0 + 6, baseline_y), _FONT, scale, colour, thickness,
                    cv2.LINE_AA)


class _FrameComposer:
    """Turns (observation, logged row) into side-by-side BGR frames."""

    def __init__(self, env: gym.Env, height_px: int, chase_every: int) -> None:
        self.env = env
        self.height_px = height_px
        self.chase_every = chase_every
        self.detector = _make_detector(env.unwrapped.config)
        self.tag_ids = env.unwrapped.config.bundle.tag_ids
        self._chase: np.ndarray | None = None
        self._composed = 0

    def camera_panel(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        image = np.asarray(obs["camera_image"])
        grey = image[:, :, 0] if image.ndim == 3 and image.shape[2] == 1 else image
        if grey.ndim == 2:
            bgr = cv2.cvtColor(np.ascontiguousarray(grey), cv2.COLOR_GRAY2BGR)
        else:
            bgr = cv2.cvtColor(np.ascontiguousarray(grey), cv2.COLOR_RGB2BGR)
        detection = self.detector.detect(grey)
        if detection.n_tags:
            corners = tuple(c.reshape(1, 4, 2).astype(np.float32) for c in detection.corners_px)
            ids = np.array(detection.tag_ids, dtype=np.int32).reshape(-1, 1)
            cv2.aruco.drawDetectedMarkers(bgr, corners, ids, _GREEN_BGR)
        if obs["tag_visible"][0] > 0.5 and obs["tag_age_s"][0] <= 1e-6:
            u, v = (int(round(float(c))) for c in obs["tag_pixel_center_px"])
            cv2.drawMarker(bgr, (u, v), _RED_BGR, cv2.MARKER_CROSS, 18, 2)
        return _resize_to_height(bgr, self.height_px)

    def chase_panel(self) -> np.ndarray:
        if self._chase is None or self._composed % self.chase_every == 0:
            rgb = self.env.render()
            self._chase = _resize_to_height(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                                            self.height_px)
        return self._chase

    def compose(self, obs: dict[str, np.ndarray], lines: list[str],
                banner: str | None = None) -> np.ndarray:
        camera = self.camera_panel(obs)
        chase = self.chase_panel()
        self._composed += 1
        frame = np.concatenate([camera, chase], axis=1)
        if frame.shape[1] % 2:  # even sizes suit every codec
            frame = frame[:, :-1]
        scale = self.height_px / 480.0
        _text_block(frame, lines, (8, 8), 0.5 * scale)
        _text_block(frame, ["onboard camera"], (8, self.height_px - int(34 * scale)),
                    0.45 * scale)
        _text_block(frame, ["chase view"], (camera.shape[1] + 8, 8), 0.45 * scale)
        if banner is not None:
            size = cv2.getTextSize(banner, _FONT, 1.0 * scale, 2)[0]
            x = max((frame.shape[1] - size[0]) // 2 - 8, 0)
            _text_block(frame, [banner], (x, self.height_px // 2 - size[1]), 1.0 * scale,
                        _GREEN_BGR if banner.startswith("LANDED") else _RED_BGR)
        return frame


def _overlay_lines(truth: dict[str, Any], obs: dict[str, np.ndarray],
                   row: dict[str, Any] | None, leg_length_m: float) -> list[str]:
    drone, pad = truth["drone_position_m"], truth["landing_point_m"]
    true_error = math.hypot(drone[0] - pad[0], drone[1] - pad[1])
    feet_above_pad = drone[2] - leg_length_m - pad[2]
    lines = [f"t {truth['time_s']:5.2f} s   phase {row['phase'] if row else '-'}",
             f"altitude {drone[2]:5.2f} m   feet above pad {feet_above_pad:5.2f} m"]
    if row is not None and np.isfinite(row["horizontal_error_m"]):
        lines.append(f"error {100 * true_error:6.1f} cm true, "
                     f"{100 * row['horizontal_error_m']:6.1f} cm estimated")
    else:
        lines.append(f"error {100 * true_error:6.1f} cm true")
    age = float(obs["tag_age_s"][0])
    lines.append("tag: detected" if age <= 1e-6 and obs["tag_visible"][0] > 0.5
                 else ("tag: never seen" if age >= 59.0 else f"tag: lost {age:4.1f} s"))
    return lines


def _banner(log: EpisodeLog) -> str:
    text = log.outcome.replace("_", " ").upper()
    if log.touchdown_error_m is not None:
        text += f"   touchdown error {100 * log.touchdown_error_m:.1f} cm"
    return text


def write_episode_video(
    scenario: str | Path,
    seed: int,
    out_path: str | Path,
    tag_source: str = "render",
    fps: int = 20,
    max_steps: int | None = None,
    chase_every: int = 1,
    height_px: int = 480,
    end_hold_s: float = 1.0,
    policy: str = "reference",
    progress: bool = False,
) -> VideoSummary:
    """:func:`record_video` with everything it made: frame count, size, the episode log.
    ``progress`` shows a bar of the steps flown."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".mp4":
        raise ValueError(f"video path {str(out_path)!r} must end in .mp4")
    if out_path.is_dir():
        raise ValueError(f"video path {str(out_path)!r} is a directory")
    # Before the episode, not at its first frame: a folder that cannot be made would
    # otherwise fail after the PyBullet env was built and the flight begun.
    check_output_file(out_path, "video path")
    seed = check_seed(seed)
    max_steps = check_max_steps(max_steps)
    fps = _check_int("fps", fps, 1, 120)
    chase_every = _check_int("chase_every", chase_every, 1, 1000)
    height_px = _check_int("height_px", height_px, 120, 2160)
    if not (isinstance(end_hold_s, (int, float)) and 0.0 <= end_hold_s <= 60.0):
        raise ValueError(f"end_hold_s must be in [0, 60] seconds, got {end_hold_s!r}")
    env = gym.make("MovingPadLanding-v0", scenario=scenario, obs_mode="rgb",
                   tag_source=tag_source, render_mode="rgb_array")
    writer: Mp4Writer | None = None
    try:
        composer = _FrameComposer(env, height_px, chase_every)
        inner = env.unwrapped
        leg_length_m = env.unwrapped.config.airframe.leg_length_m
        frames = 0
        frame_size = (0, 0)
        final: dict[str, Any] = {}

        def write(frame: np.ndarray, count: int) -> None:
            nonlocal writer, frames, frame_size
            # yuv420p wants even sizes: drop an odd last row or column.
            frame = frame[:frame.shape[0] // 2 * 2, :frame.shape[1] // 2 * 2]
            if writer is None:
                out_path.parent.mkdir(parents=True, exist_ok=True)
                size = frame_size = (frame.shape[1], frame.shape[0])
                writer = Mp4Writer(out_path, size, fps)
            for _ in range(count):
                writer.write(frame)
            frames += count

        limit = max_steps or env.spec.max_episode_steps or None
        bar = tqdm(total=limit, desc=f"video {Path(str(scenario)).stem} seed {seed}",
                   unit="step", disable=not progress, leave=False, dynamic_ncols=True)

        def on_row(obs: dict[str, np.ndarray], row: dict[str, Any] | None) -> None:
            # Frame j shows simulated time j / fps: write the frames due by now.
            truth = inner.truth()
            due = math.floor(truth["time_s"] * fps + 1e-6) + 1 - frames
            if row is not None:
                bar.update(1)
            if row is None:
                final["obs"] = obs
                final["due"] = max(due, 0)
                return
            final["row"] = row
            if due > 0:
                write(composer.compose(obs, _overlay_lines(truth, obs, row, leg_length_m)),
                      due)

        try:
            log = run_logged_episode(env, scenario, seed, policy, max_steps, on_row)
        finally:
            bar.close()
        hold = round(end_hold_s * fps)
        if final["due"] + hold > 0:
            lines = _overlay_lines(inner.truth(), final["obs"], final.get("row"),
                                   leg_length_m)
            write(composer.compose(final["obs"], lines, _banner(log)), final["due"] + hold)
    finally:
        if writer is not None:
            writer.close()
        env.close()
    return VideoSummary(out_path, frames, frame_size[0], frame_size[1], fps, log)


def record_video(
    scenario: str | Path,
    seed: int,
    out_path: str | Path,
    tag_source: str = "render",
    fps: int = 20,
    max_steps: int | None = None,
    chase_every: int = 1,
    height_px: int = 480,
    end_hold_s: float = 1.0,
    policy: str = "reference",
) -> Path:
    """Fly one seeded episode of ``policy`` and write it to ``out_path`` (.mp4).

    Args:
        scenario: scenario name or YAML path.
        seed: the episode's reset seed (the evaluation protocol's episode).
        out_path: the ``.mp4`` to write (its folder is created).
        tag_source: ``render`` (default: the camera image feeds the detector, as shown) or
            ``geometric`` (the analytic tag sensor; the image is still shown and detected).
        fps: frames per second of simulated time (20 = every control step).
        max_steps: stop after this many steps (None: the whole episode).
        chase_every: render the chase view every N frames and reuse it in between (each
            render is ~40 ms).
        height_px: frame height; each panel is scaled to it (480: a 1280x480 frame).
        end_hold_s: how long the last frame, with the outcome, is held.
        policy: ``reference`` (default; the overlay shows its phase and estimates),
            ``reference:constant_velocity``, ``reference:fast_descent``, ``random`` or
            ``ppo:PATH`` of an agent that reads the ``sensors`` observation (the video's
            camera env carries it).

    Returns:
        ``out_path``. Frames: one per ``1 / fps`` s of the episode, the final observation,
        then ``round(end_hold_s * fps)`` copies of it.

    Raises:
        ValueError: bad path, scenario or parameter. RuntimeError: no MP4 writer works
            here (H.264 needs imageio-ffmpeg, the ``video`` extra; without it OpenCV's
            ``mp4v`` is used, with a warning).
    """
    return write_episode_video(scenario, seed, out_path, tag_source, fps, max_steps,
                               chase_every, height_px, end_hold_s, policy).path


# ---------------------------------------------------------------------- command line
def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``uav-land video``."""
    add_episode_arguments(parser, tag_source="render")
    parser.add_argument("--out", default=None,
                        help="the .mp4 to write (default: runs/videos/SCENARIO_seedN.mp4)")
    parser.add_argument("--fps", type=int, default=20,
                        help="frames per simulated second (default: 20, one per step)")
    parser.add_argument("--chase-every", type=int, default=1,
                        help="render the chase view every N frames (default: 1; 2-4 is "
                        "faster)")
    parser.add_argument("--height", type=int, default=480,
                        help="frame height in pixels (default: 480)")
    parser.add_argument("--policy", default="reference",
                        help="reference (default), reference:constant_velocity, "
                        "reference:fast_descent, random, or "
                        f"ppo:PATH of an agent on sensors observations. Warning: {PPO_TRUST_NOTE}")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress bar")


def run_video(args: argparse.Namespace) -> int:
    """``uav-land video``: 0 on success, 2 (with a message) on bad input, 1 if MP4 fails."""
    scenario, seed = episode_arguments(args)
    out = (Path(args.out) if args.out is not None
           else Path("runs/videos") / f"{Path(str(scenario)).stem}_seed{seed}.mp4")
    try:
        summary = write_episode_video(scenario, seed, out, args.tag_source, args.fps,
                                      args.max_steps, args.chase_every, args.height,
                                      policy=args.policy, progress=not args.no_progress)
    except (ValueError, TypeError) as error:
        print(f"uav-land video: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:
        print(f"uav-land video: error: {error}", file=sys.stderr)
        return 1
    size_mb = summary.path.stat().st_size / 1e6
    print(f"{summary.log.scenario} seed {seed}: {summary.log.outcome} after "
          f"{len(summary.log)} steps")
    print(f"wrote {summary.path} ({summary.frames} frames, {summary.width_px}x"
          f"{summary.height_px} at {summary.fps} fps, {size_mb:.1f} MB)")
    return 0

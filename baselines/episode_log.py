"""One episode of the reference policy, logged step by step for plots and videos.

Each row ``k`` of an :class:`EpisodeLog` is the moment the policy decided action ``k``:
the observation it saw, what it estimated (its telemetry), what it commanded, and the
simulator truth at that instant. Truth is read here, on the evaluation side, from the
env's truth snapshot (``env.unwrapped.truth()``); the policy never sees it. After the last
row, ``final_drone_position_m`` and ``final_landing_point_m`` hold the truth at the end
of the episode (the touchdown, for a landing).

Example::

    from baselines.episode_log import EpisodeLog, record_episode
    log = record_episode("seed_straight", seed=0)
    log.save("results/episode.npz")          # + results/episode.json (metadata)
    log = EpisodeLog.load("results/episode.npz")
    print(log.outcome, log.touchdown_error_m, len(log))

Rows where a quantity does not exist hold NaN: the GPS fix between fixes, the tag
filter before the tag was first seen, every telemetry column for a policy that keeps
none (``random``, ``ppo:PATH``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import uav_land_env  # noqa: F401  (registers the env id)
from baselines.arguments import non_negative_int, positive_int

LOG_FORMAT_VERSION = 1
#: Order of the rover EKF's state and of its covariance diagonal.
EKF_STATE_NAMES = ("x_m", "y_m", "vx_mps", "vy_mps", "yaw_rad")
#: ``outcome`` of an episode cut short by ``max_steps`` (the env's own are in env.OUTCOMES).
STOPPED = "stopped"
TIMEOUT = "timeout"
DEFAULT_SCENARIO = "seed_straight"

# The scalar fields go to the JSON sidecar, the array fields to the .npz.
_SCALAR_FIELDS = ("scenario", "seed", "policy", "tag_source", "outcome", "success",
                  "touchdown_error_m", "impact_speed_mps", "control_dt_s",
                  "landing_gear_height_m")
_FINAL_FIELDS = ("final_drone_position_m", "final_landing_point_m")


@dataclass(frozen=True, eq=False)
class EpisodeLog:
    """Per-step record of one episode (``N`` rows; module docstring for the row timing).

    Truth (world ENU, SI): ``drone_position_m`` (N, 3) body centre,
    ``drone_velocity_mps`` (N, 3), ``rover_position_m`` (N, 2), ``rover_velocity_mps``
    (N, 2), ``rover_yaw_rad`` (N,), ``landing_point_m`` (N, 3) (pad origin, the centre
    of tag 19, at the pad top).

    Observation: ``drone_estimated_position_m`` (N, 3) (the autopilot's, drifting),
    ``gps_fix_m`` (N, 2) (the rover GPS fix on the rows where a new one arrived, else
    NaN), ``tag_visible`` (N,) bool, ``tag_age_s`` (N,).

    Policy telemetry: ``phase`` (N,) str, ``ekf_state`` (N, 5) and
    ``ekf_covariance_diag`` (N, 5) in :data:`EKF_STATE_NAMES` order,
    ``tag_filter_position_m`` (N, 2), ``tag_velocity_mps`` (N, 2) (the rover velocity the
    MPC feeds forward: the tag filter's, the EKF's before the tag is seen),
    ``height_above_pad_m``, ``horizontal_error_m``,
    ``aim_error_m``, ``allowed_error_m`` (N,), and ``action`` (N, 4) ``[vx, vy, vz,
    yaw_rate]`` as sent to the env.

    Episode: ``scenario``, ``seed``, ``policy``, ``tag_source``, ``outcome`` (an env
    outcome, ``"timeout"`` for the registered time limit, ``"stopped"`` for
    ``max_steps``), ``success``, ``touchdown_error_m`` and ``impact_speed_mps`` (None
    unless the env reported them), ``control_dt_s``, ``landing_gear_height_m``.
    """

    scenario: str
    seed: int
    policy: str
    tag_source: str
    outcome: str
    success: bool
    touchdown_error_m: float | None
    impact_speed_mps: float | None
    control_dt_s: float
    landing_gear_height_m: float
    time_s: np.ndarray
    drone_position_m: np.ndarray
    drone_velocity_mps: np.ndarray
    rover_position_m: np.ndarray
    rover_velocity_mps: np.ndarray
    rover_yaw_rad: np.ndarray
    landing_point_m: np.ndarray
    drone_estimated_position_m: np.ndarray
    gps_fix_m: np.ndarray
    tag_visible: np.ndarray
    tag_age_s: np.ndarray
    phase: np.ndarray
    ekf_state: np.ndarray
    ekf_covariance_diag: np.ndarray
    tag_filter_position_m: np.ndarray
    tag_velocity_mps: np.ndarray
    height_above_pad_m: np.ndarray
    horizontal_error_m: np.ndarray
    aim_error_m: np.ndarray
    allowed_error_m: np.ndarray
    action: np.ndarray
    final_drone_position_m: np.ndarray
    final_landing_point_m: np.ndarray

    def __post_init__(self) -> None:
        rows = {name: np.shape(getattr(self, name))[:1] for name in row_fields()}
        lengths = set(rows.values())
        if len(lengths) != 1 or () in lengths:
            raise ValueError(f"every per-step array needs the same number of rows, got {rows}")
        if len(self) == 0:
            raise ValueError("an episode log needs at least one step")
        for name in _FINAL_FIELDS:
            shape = np.shape(getattr(self, name))
            if shape != (3,):
                raise ValueError(f"{name} must have shape (3,), got {shape}")

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def true_horizontal_error_m(self) -> np.ndarray:
        """Horizontal distance from the drone to the landing point (truth), (N,)."""
        offset = self.drone_position_m[:, :2] - self.landing_point_m[:, :2]
        return np.hypot(offset[:, 0], offset[:, 1])

    @property
    def tag_acquired_index(self) -> int | None:
        """First row with a fresh tag detection, or None when the tag was never seen."""
        seen = np.flatnonzero(self.tag_visible)
        return int(seen[0]) if seen.size else None

    def metadata(self) -> dict[str, Any]:
        """The scalar fields (JSON-serialisable), plus the format version and step count."""
        return {"format_version": LOG_FORMAT_VERSION, "steps": len(self),
                **{name: getattr(self, name) for name in _SCALAR_FIELDS}}

    def save(self, path: str | Path) -> Path:
        """Write ``path`` (a compressed ``.npz``) and its metadata sidecar ``path.json``.

        The metadata is also stored inside the ``.npz``, so the archive alone loads.
        Returns the ``.npz`` path.
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"episode log path {str(path)!r} must end in .npz")
        if path.is_dir():
            raise ValueError(f"episode log path {str(path)!r} is a directory")
        path.parent.mkdir(parents=True, exist_ok=True)
        metadata = json.dumps(self.metadata(), indent=2)
        arrays = {name: getattr(self, name) for name in (*row_fields(), *_FINAL_FIELDS)}
        np.savez_compressed(path, metadata_json=np.array(metadata), **arrays)
        path.with_suffix(".json").write_text(metadata + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path) -> EpisodeLog:
        """Read a log written by :meth:`save` (the sidecar JSON is not needed)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"episode log {str(path)!r} does not exist (write one with "
                             "record_episode(...).save(path) or `uav-land plots --scenario`)")
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {name: archive[name] for name in archive.files}
        except (OSError, ValueError, zipfile.BadZipFile) as error:
            raise ValueError(f"episode log {str(path)!r} is not a readable .npz: {error}") from None
        expected = {"metadata_json", *row_fields(), *_FINAL_FIELDS}
        missing = sorted(expected - set(arrays))
        if missing:
            raise ValueError(f"episode log {str(path)!r} lacks {', '.join(missing)}; is it an "
                             "EpisodeLog file?")
        metadata = json.loads(str(arrays.pop("metadata_json")))
        version = metadata.get("format_version")
        if version != LOG_FORMAT_VERSION:
            raise ValueError(f"episode log {str(path)!r} has format version {version!r}; this "
                             f"code reads version {LOG_FORMAT_VERSION}")
        scalars = {name: metadata[name] for name in _SCALAR_FIELDS}
        return cls(**scalars, **{name: arrays[name] for name in expected - {"metadata_json"}})


def row_fields() -> tuple[str, ...]:
    """Names of the per-step array fields of :class:`EpisodeLog`."""
    skip = {*_SCALAR_FIELDS, *_FINAL_FIELDS}
    return tuple(f.name for f in dataclasses.fields(EpisodeLog) if f.name not in skip)


# ---------------------------------------------------------------------- recording
_TRUTH_FIELDS = ("drone_position_m", "drone_velocity_mps", "rover_position_m",
                 "rover_velocity_mps", "rover_yaw_rad", "landing_point_m")


def _truth_row(truth: dict[str, Any]) -> dict[str, Any]:
    return {name: truth[name] for name in _TRUTH_FIELDS}


def _nan_if_none(value: Any, size: int) -> np.ndarray:
    return np.full(size, np.nan) if value is None else np.asarray(value, dtype=float)


def _observation_row(obs: dict[str, np.ndarray]) -> dict[str, Any]:
    if "rover_gps_new" not in obs:  # state observations: truth, no sensor readings
        return {"drone_estimated_position_m": np.asarray(obs["drone_position_m"], dtype=float),
                "gps_fix_m": np.full(2, np.nan), "tag_visible": False, "tag_age_s": math.nan}
    gps_new = bool(obs["rover_gps_new"][0] > 0.5)
    return {
        "drone_estimated_position_m": np.asarray(obs["drone_position_m"], dtype=float),
        "gps_fix_m": (np.asarray(obs["rover_gps_position_m"], dtype=float) if gps_new
                      else np.full(2, np.nan)),
        "tag_visible": bool(obs["tag_visible"][0] > 0.5 and obs["tag_age_s"][0] <= 1e-6),
        "tag_age_s": float(obs["tag_age_s"][0]),
    }


def _telemetry_row(telemetry: dict[str, Any] | None) -> dict[str, Any]:
    t = telemetry or {}
    scalar = {name: float(t.get(name, math.nan)) for name in
              ("height_above_pad_m", "horizontal_error_m", "aim_error_m", "allowed_error_m")}
    return {
        "phase": str(t.get("phase", "n/a")),
        "ekf_state": _nan_if_none(t.get("ekf_state"), len(EKF_STATE_NAMES)),
        "ekf_covariance_diag": _nan_if_none(t.get("ekf_covariance_diag"),
                                            len(EKF_STATE_NAMES)),
        "tag_filter_position_m": _nan_if_none(t.get("tag_filter_position_m"), 2),
        "tag_velocity_mps": _nan_if_none(t.get("tag_velocity_mps"), 2),
        **scalar,
    }


def _build_policy(policy: str, env: gym.Env, seed: int) -> tuple[Any, bool]:
    """The policy object, and whether it keeps reference telemetry."""
    if policy == "reference":
        # The module, not the package: under pytest, tests/controllers/__init__.py
        # shadows the package's __init__ (submodules still resolve to the real ones).
        from controllers.reference_policy import ReferencePolicy

        return ReferencePolicy.for_env(env, record_telemetry=True), True
    from baselines.evaluate import make_policy

    return make_policy(policy, env, seed), False


def check_seed(seed: Any) -> int:
    """``seed`` as a non-negative int, else a ValueError that says so."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def check_max_steps(max_steps: Any) -> int | None:
    """``max_steps`` as a positive int or None, else a ValueError that says so."""
    if max_steps is None:
        return None
    if (isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer))
            or max_steps < 1):
        raise ValueError(f"max_steps must be a positive integer or None, got {max_steps!r}")
    return int(max_steps)


def record_episode(
    scenario: str | Path,
    seed: int,
    policy: str = "reference",
    tag_source: str = "geometric",
    max_steps: int | None = None,
    video: bool = False,
) -> EpisodeLog:
    """Run one seeded episode and log it (``obs_mode="sensors"``, ``"rgb"`` with ``video``, or
    ``"state"`` for a PPO agent trained on state observations: no raw GPS or tag columns).

    The episode is the evaluation protocol's (``baselines.evaluate``): the registered env
    with its 2400-step limit reset with ``seed``, so ``max_steps`` cuts the very same
    episode short (outcome ``"stopped"``) rather than making a different, shorter one.

    Args:
        scenario: scenario name or YAML path.
        seed: the episode's reset seed.
        policy: ``reference`` (with telemetry), ``random`` or ``ppo:PATH`` (no telemetry:
            those columns are NaN).
        tag_source: ``geometric`` or ``render``.
        max_steps: stop after this many steps (None: run to the episode's end).
        video: run with ``obs_mode="rgb"`` (the camera image is rendered every step, as
            for a video; the log itself is the same). ``baselines.video`` writes the MP4.
    """
    seed = check_seed(seed)
    max_steps = check_max_steps(max_steps)
    obs_mode = "rgb" if video else "sensors"
    from baselines.evaluate import learned_observation_mode

    if learned_observation_mode(policy) == "state":
        if video:
            raise ValueError(f"{policy!r} flies on state observations; a video shows the "
                             "camera image of a sensors episode: use a sensors agent")
        # The agent needs truth; the log then has no raw GPS or tag columns (NaN).
        obs_mode = "state"
    env = gym.make("MovingPadLanding-v0", scenario=scenario, tag_source=tag_source,
                   obs_mode=obs_mode)
    try:
        return run_logged_episode(env, scenario, seed, policy, max_steps)
    finally:
        env.close()


def run_logged_episode(
    env: gym.Env,
    scenario: str | Path,
    seed: int,
    policy: str = "reference",
    max_steps: int | None = None,
    on_row: Callable[[dict[str, np.ndarray], dict[str, Any] | None], None] | None = None,
) -> EpisodeLog:
    """Run and log one episode in a ready ``env`` (not closed here).

    ``on_row(obs, row)`` is called with each row's observation and logged values (the
    keys of :func:`row_fields`) once the policy has acted on it, and a last time with the
    final observation and ``row=None`` after the episode ends.
    """
    seed = check_seed(seed)
    max_steps = check_max_steps(max_steps)
    agent, has_telemetry = _build_policy(policy, env, seed)
    inner = env.unwrapped
    config = inner.config
    rows: list[dict[str, Any]] = []
    obs, info = env.reset(seed=seed)
    terminated = truncated = False
    while not (terminated or truncated):
        if max_steps is not None and len(rows) >= max_steps:
            break
        truth = inner.truth()
        row = {"time_s": truth["time_s"], **_truth_row(truth), **_observation_row(obs)}
        action, _ = agent.predict(obs, state=None, episode_start=np.array([not rows]),
                                  deterministic=True)
        telemetry = agent.history[0][-1] if has_telemetry else None
        row.update(_telemetry_row(telemetry), action=np.asarray(action, dtype=float).reshape(4))
        rows.append(row)
        if on_row is not None:
            on_row(obs, row)
        obs, _, terminated, truncated, info = env.step(action)
    if on_row is not None:
        on_row(obs, None)
    final = inner.truth()
    if terminated:
        outcome = info["outcome"]
    else:
        outcome = TIMEOUT if truncated else STOPPED
    columns = {name: np.array([row[name] for row in rows]) for name in row_fields()}
    columns["phase"] = columns["phase"].astype(str)
    return EpisodeLog(
        scenario=str(scenario),
        seed=seed,
        policy=policy,
        tag_source=env.unwrapped.tag_source,
        outcome=outcome,
        success=outcome == "landed",
        touchdown_error_m=_optional_float(info.get("touchdown_error_m")),
        impact_speed_mps=_optional_float(info.get("impact_speed_mps")),
        control_dt_s=float(config.sim.control_dt_s),
        landing_gear_height_m=float(config.airframe.leg_length_m),
        final_drone_position_m=final["drone_position_m"],
        final_landing_point_m=final["landing_point_m"],
        **columns,
    )


def _optional_float(value: Any) -> float | None:
    return None if value is None else float(value)


# ---------------------------------------------------------------------- command line


def add_episode_arguments(parser: argparse.ArgumentParser, tag_source: str) -> None:
    """``--scenario``, ``--seed``, ``--tag-source``, ``--max-steps`` (shared by plots, video).

    ``--scenario`` and ``--seed`` default to None, so that a caller can tell a value that
    was given from one that was not; :func:`episode_arguments` fills in the defaults.
    """
    parser.add_argument("--scenario", default=None,
                        help=f"scenario name or YAML path (default: {DEFAULT_SCENARIO})")
    parser.add_argument("--seed", type=non_negative_int, default=None,
                        help="episode seed (default: 0)")
    parser.add_argument("--tag-source", default=tag_source, choices=["geometric", "render"],
                        help=f"geometric (analytic) or render (camera image + detector); "
                        f"default: {tag_source}")
    parser.add_argument("--max-steps", type=positive_int, default=None,
                        help="stop the episode after this many 20 Hz steps (default: run to "
                        "its end)")


def episode_arguments(args: argparse.Namespace) -> tuple[str, int]:
    """``(scenario, seed)`` from parsed :func:`add_episode_arguments`, defaults filled in."""
    scenario = args.scenario if args.scenario is not None else DEFAULT_SCENARIO
    seed = args.seed if args.seed is not None else 0
    return scenario, seed

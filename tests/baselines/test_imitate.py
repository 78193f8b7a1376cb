"""DAgger from the reference policy: config checks, allocation, the fit, a tiny run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.imitate import IMITATION_SEED_BASE, Student, _allocate, imitate  # noqa: E402
from baselines.imitation_config import (  # noqa: E402
    MixtureComponent,
    load_imitation_config,
)

TINY = """
obs_mode: {obs_mode}
student:
  net_arch: [16]
  norm_obs_keys: [home_offset_m, drone_velocity_mps]
dagger:
  iterations: 2
  episodes_per_iteration: 2
  teacher_share: [1.0, 0.0]
  epochs: 2
  batch_size: 64
  max_episode_steps: 40
curriculum:
  advance_at_success: 0.0
  levels:
    - - {{scenario: seed_straight}}
    - - {{name: fast, scenario: seed_straight, overrides: {{rover.speed_mps: 1.0}}}}
selection:
  scenarios: [seed_straight]
  episodes_per_scenario: 1
"""


def _write(tmp_path: Path, text: str, name: str = "imitate.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _random_observations(student: Student, rng: np.random.Generator, n: int
                         ) -> dict[str, np.ndarray]:
    """``n`` standard-normal learner observations in the student's observation space."""
    return {key: rng.normal(size=(n, *space.shape)).astype(np.float32)
            for key, space in student.model.observation_space.spaces.items()}


def test_tiny_run_writes_a_student_and_its_history(tmp_path: Path) -> None:
    config = _write(tmp_path, TINY.format(obs_mode="sensors"))
    out = tmp_path / "out"
    model = imitate(config, out, progress=False, command="test")
    assert model == out / "model.zip" and model.is_file()
    assert (out / "vecnormalize.pkl").is_file() and (out / "final" / "model.zip").is_file()
    assert (out / "imitation_curve.png").is_file()
    record = json.loads((out / "imitate.json").read_text())
    first, second = record["history"]
    # Every episode is truncated at 40 steps and every step is labelled.
    assert first["samples"] == 80 and second["samples"] == 160
    assert record["labelled_env_steps"] == 160
    # The first iteration is the teacher's (share 1.0): no measured student success, so no
    # advance even at advance_at_success 0; the second is the student's, measured: advance.
    assert not first["advanced"] and first["student_success"] is None
    assert second["advanced"] and second["student_success"] is not None
    assert set(second["student_outcomes"]) == {"seed_straight"}
    assert record["selected_iteration"] in (0, 1)
    assert set(first["selection"]["scenarios"]) == {"seed_straight"}


def test_the_fit_learns_a_label_the_observation_determines(tmp_path: Path) -> None:
    config = load_imitation_config(_write(tmp_path, TINY.format(obs_mode="state")))
    student = Student(config, seed=0)
    rng = np.random.default_rng(0)
    n = 2048
    obs = _random_observations(student, rng, n)
    labels = np.stack([0.5 * obs["pad_offset_m"][:, 0], -0.3 * obs["pad_offset_m"][:, 1],
                       0.2 * obs["home_offset_m"][:, 2], np.zeros(n)], axis=1)
    student.update_statistics(obs)
    first = student.fit(obs, labels, rng)
    for _ in range(30):
        last = student.fit(obs, labels, rng)
    student.close()
    assert last < 0.1 * first


def test_near_pad_samples_weigh_more_in_the_fit(tmp_path: Path) -> None:
    """Two contradicting labels for the same observations: the weighted fit settles near the
    near-pad label, in proportion to the weights (the weighted mean minimises weighted MSE)."""
    text = TINY.format(obs_mode="state").replace(
        "max_episode_steps: 40", "max_episode_steps: 40\n  near_pad_weight: 9.0\n"
        "  near_pad_distance_m: 1.0")
    config = load_imitation_config(_write(tmp_path, text))
    assert config.near_pad_weight == 9.0 and config.near_pad_distance_m == 1.0
    student = Student(config, seed=0)
    rng = np.random.default_rng(0)
    n = 1024
    obs = {key: np.zeros((2 * n, *space.shape), np.float32)
           for key, space in student.model.observation_space.spaces.items()}
    labels = np.zeros((2 * n, 4))
    labels[:n, 0] = 1.0                                  # near the pad: vx = 1
    distance = np.concatenate([np.full(n, 0.5), np.full(n, 3.0)])
    student.update_statistics(obs)
    for _ in range(20):
        student.fit(obs, labels, rng, distance)
    vx = student.act({k: v[0] for k, v in obs.items()})[0]
    student.close()
    assert vx == pytest.approx(0.9, abs=0.05)


def test_input_noise_stops_the_fit_from_copying_an_input(tmp_path: Path) -> None:
    """The label is one normalised input. Without noise the fit copies it (slope 1); with
    noise of std 1 on that input the least-squares slope is 1 / (1 + 1) = 0.5, the
    attenuation of regression on a noisy regressor, while an input left clean is still
    copied."""
    slopes = {}
    for noise in (0.0, 1.0):
        text = TINY.format(obs_mode="sensors").replace(
            "max_episode_steps: 40", "max_episode_steps: 40\n  input_noise: "
            f"{{home_offset_m: {noise}}}")
        config = load_imitation_config(_write(tmp_path, text))
        assert config.input_noise == (("home_offset_m", noise),)
        student = Student(config, seed=0)
        rng = np.random.default_rng(0)
        n = 4096
        obs = {key: np.zeros((n, *space.shape), np.float32)
               for key, space in student.model.observation_space.spaces.items()}
        obs["home_offset_m"] = rng.normal(size=(n, 3)).astype(np.float32)
        obs["drone_velocity_mps"] = rng.normal(size=(n, 3)).astype(np.float32)
        labels = np.stack([0.5 * obs["home_offset_m"][:, 0],
                           0.5 * obs["drone_velocity_mps"][:, 0], np.zeros(n), np.zeros(n)],
                          axis=1)
        student.update_statistics(obs)
        for _ in range(15):
            student.fit(obs, labels, rng)
        probe = {k: np.zeros(v.shape[1:], np.float32) for k, v in obs.items()}
        probe["home_offset_m"][0] = probe["drone_velocity_mps"][0] = 1.0
        vx, vy = student.act(probe)[:2]
        student.close()
        slopes[noise] = (vx / 0.5, vy / 0.5)
    assert slopes[0.0] == pytest.approx((1.0, 1.0), abs=0.1)
    assert slopes[1.0][0] == pytest.approx(0.5, abs=0.1)
    assert slopes[1.0][1] == pytest.approx(1.0, abs=0.1)


def test_the_fit_refuses_malformed_weights() -> None:
    from baselines.action_fit import fit_action_mean

    with pytest.raises(ValueError, match="weights must be 3 finite"):
        fit_action_mean(None, None, {}, np.zeros((3, 4)), 1, 2, np.random.default_rng(0),
                        weights=np.array([1.0, np.nan, 1.0]))


def test_practice_goes_where_the_student_fails() -> None:
    good = MixtureComponent("good", "seed_straight", {}, 1.0, 0)
    bad = MixtureComponent("bad", "circle", {}, 1.0, 0)
    picks = _allocate([good, bad], {"good": 0.0, "bad": 1.0}, 6000,
                      np.random.default_rng(0))
    share = sum(p.name == "bad" for p in picks) / len(picks)
    assert share == pytest.approx(1.1 / 1.2, abs=0.02)


@pytest.mark.parametrize(("text", "message"), [
    ("obs_mode: rgb\n", "obs_mode must be one of"),
    (TINY.format(obs_mode="sensors").replace("net_arch: [16]", "net_arch: [16]\n  wings: 2"),
     r"student: unknown key\(s\) \['wings'\]"),
    (TINY.format(obs_mode="sensors").replace("scenario: seed_straight}", "scenario: nope}", 1),
     r"levels\[0\]\[0\].*nope"),
    (TINY.format(obs_mode="state"), "norm_obs_keys.*not in the state learner"),
    (TINY.format(obs_mode="sensors").replace("iterations: 2", "iterations: 0"),
     r"dagger.iterations must be an integer in \[1"),
    (TINY.format(obs_mode="sensors").replace("[1.0, 0.0]", "[1.5]"),
     r"teacher_share\[0\]"),
    ("obs_mode: sensors\n: [\n", "not valid YAML"),
    # An extra may be normalised only when the student reads it.
    (TINY.format(obs_mode="sensors").replace("[home_offset_m, drone_velocity_mps]",
                                             "[home_offset_m, last_command]"),
     r"norm_obs_keys.*with its extras.*last_command"),
    # Input noise is in standard deviations of a normalised input: only those may be named.
    (TINY.format(obs_mode="sensors").replace("max_episode_steps: 40", "max_episode_steps: 40"
                                             "\n  input_noise: {tag_offset_m: 0.5}"),
     r"input_noise names 'tag_offset_m', which is not in student.norm_obs_keys"),
    (TINY.format(obs_mode="sensors").replace("max_episode_steps: 40", "max_episode_steps: 40"
                                             "\n  input_noise: {home_offset_m: -1}"),
     r"dagger.input_noise.home_offset_m"),
    (TINY.format(obs_mode="sensors").replace("obs_mode: sensors", "obs_mode: sensors\n"
                                             "teacher: reference:fast"),
     "teacher must be one of reference, reference:constant_velocity"),
])
def test_bad_configs_name_the_problem(tmp_path: Path, text: str, message: str) -> None:
    if "state" in text and "norm_obs_keys" in message:
        text = text.replace("[home_offset_m, drone_velocity_mps]", "[tag_offset_m]")
    with pytest.raises(ValueError, match=message):
        load_imitation_config(_write(tmp_path, text))


def test_training_overrides_go_under_every_component_but_not_the_selection(
        tmp_path: Path) -> None:
    from baselines.imitate import Episodes

    text = TINY.format(obs_mode="state").replace(
        "[home_offset_m, drone_velocity_mps]", "[home_offset_m]").replace(
        "student:", "training_overrides: {sensors.gps.noise_m: 0.0, rover.speed_mps: 0.25}\n"
        "student:")
    config = load_imitation_config(_write(tmp_path, text))
    plain, fast = config.components
    assert config.training_overrides == {"sensors.gps.noise_m": 0.0, "rover.speed_mps": 0.25}
    assert plain.overrides == {"sensors.gps.noise_m": 0.0, "rover.speed_mps": 0.25}
    # The component's own keys win; its name is from its own overrides.
    assert fast.overrides == {"sensors.gps.noise_m": 0.0, "rover.speed_mps": 1.0}
    assert (plain.name, fast.name) == ("seed_straight", "fast")
    # The flights build their worlds from the merged overrides; the selection flies the
    # plain scenario.
    episodes = Episodes(config)
    trained = episodes.env(plain.scenario, plain.overrides).unwrapped.config
    selected = episodes.env("seed_straight", {}).unwrapped.config
    assert trained.sensors.gps.noise_m == 0.0 and trained.rover.speed_mps == 0.25
    assert selected.sensors.gps.noise_m == 1.2 and selected.rover.speed_mps == 0.5
    episodes.close()


@pytest.mark.parametrize(("block", "message"), [
    ("training_overrides: [1, 2]\n", "training_overrides must be a mapping of dotted env keys"),
    ("training_overrides: {sensors.gps.noise_m: -1.0}\n",
     r"levels\[0\]\[0\] \(with training_overrides\).*sensors.gps.noise_m"),
])
def test_bad_training_overrides_name_the_problem(tmp_path: Path, block: str,
                                                 message: str) -> None:
    text = TINY.format(obs_mode="sensors").replace("student:", block + "student:")
    with pytest.raises(ValueError, match=message):
        load_imitation_config(_write(tmp_path, text))


def test_missing_file_and_init_model_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        load_imitation_config(tmp_path / "none.yaml")
    with pytest.raises(ValueError, match="init_model is not supported"):
        imitate(tmp_path / "none.yaml", tmp_path / "out", init_model="x")


def test_training_seeds_are_not_the_protocols() -> None:
    assert IMITATION_SEED_BASE > 100_000


def test_a_sensors_student_never_reads_privileged_information(tmp_path: Path, monkeypatch):
    """At evaluation the student gets the sensors observation and nothing else: the env is
    a sensors env, the model's inputs are the sensors learner features (no truth keys), and
    the evaluation runs with the privileged observation made to fail if anyone reads it."""
    from baselines.evaluate import evaluate
    from baselines.policy_loading import ppo_observation_mode
    from uav_land_env.env import MovingPadLandingEnv
    from uav_land_env.wrappers import LEARNER_LAYOUTS

    model = imitate(_write(tmp_path, TINY.format(obs_mode="sensors")), tmp_path / "out",
                    progress=False, iterations=1, episodes_per_iteration=1)
    assert ppo_observation_mode(model) == "sensors"

    def forbidden(self):
        raise AssertionError("the privileged observation was read during evaluation")

    monkeypatch.setattr(MovingPadLandingEnv, "privileged_observation", forbidden)
    seen_keys: list[set[str]] = []
    from baselines.numpy_actor import NumpyActor

    real_call = NumpyActor.__call__

    def spy(self, observation, *args, **kwargs):  # what the actor network is given
        seen_keys.append(set(observation))
        return real_call(self, observation, *args, **kwargs)

    monkeypatch.setattr(NumpyActor, "__call__", spy)
    # A short episode: the scenario ends it out of bounds once the drone is 12 m from the
    # rover (the untrained student would otherwise fly the whole 2 min time limit).
    scenario = _write(tmp_path, "rover:\n  speed_mps: 2.0\ntask:\n  max_rover_distance_m: 12.0\n",
                      "short.yaml")
    (record,) = evaluate(f"ppo:{model}", str(scenario), episodes=1, progress=False)
    assert record.steps > 20 and len(seen_keys) == record.steps
    assert all(keys == set(LEARNER_LAYOUTS["sensors"]) for keys in seen_keys)
    assert not set(LEARNER_LAYOUTS["sensors"]) & {"pad_offset_m", "relative_position_m",
                                                  "rover_position_m"}


def test_the_teacher_is_the_recipes(tmp_path: Path) -> None:
    from baselines.imitate import Episodes

    default = load_imitation_config(_write(tmp_path, TINY.format(obs_mode="sensors")))
    assert default.teacher == "reference"
    pinned = load_imitation_config(_write(tmp_path, TINY.format(obs_mode="sensors").replace(
        "obs_mode: sensors", "obs_mode: sensors\nteacher: reference:constant_velocity")))
    episodes = Episodes(pinned)
    episodes.env("seed_straight", {})
    assert not episodes.teacher.config.predict_pad_turn  # the seed's pad model
    for env in episodes._envs.values():
        env.close()
    fast = Episodes(load_imitation_config(_write(tmp_path, TINY.format(obs_mode="sensors")
                                                 .replace("obs_mode: sensors", "obs_mode: "
                                                          "sensors\nteacher: "
                                                          "reference:fast_descent"))))
    fast.env("seed_straight", {})
    assert fast.teacher.config.guidance.descent_rate_per_m > 0.0
    for env in fast._envs.values():
        env.close()


def test_a_student_with_optional_features_is_trained_and_evaluated_with_them(
        tmp_path: Path, monkeypatch) -> None:
    """``student.extras`` adds learner features; the saved model's space names them, and
    ``ppo:PATH`` builds them for it from the raw sensors observation."""
    from baselines.evaluate import evaluate
    from baselines.numpy_actor import NumpyActor
    from uav_land_env.wrappers import learner_extras_of

    text = TINY.format(obs_mode="sensors").replace(
        "  net_arch: [16]", "  net_arch: [16]\n  extras: [battery_reserve]")
    model_path = imitate(_write(tmp_path, text), tmp_path / "out", progress=False,
                         iterations=1, episodes_per_iteration=1)
    from stable_baselines3 import PPO

    assert learner_extras_of(PPO.load(str(model_path)).observation_space) == ("battery_reserve",)
    seen: list[float] = []
    real_call = NumpyActor.__call__

    def spy(self, observation, *args, **kwargs):
        seen.append(float(np.asarray(observation["battery_reserve"]).reshape(-1)[0]))
        return real_call(self, observation, *args, **kwargs)

    monkeypatch.setattr(NumpyActor, "__call__", spy)
    scenario = _write(tmp_path, "rover:\n  speed_mps: 2.0\ntask:\n  max_rover_distance_m: 12.0\n"
                      "faults:\n  low_battery:\n    initial_soc: [0.16, 0.16]\n", "short.yaml")
    (record,) = evaluate(f"ppo:{model_path}", str(scenario), episodes=1, progress=False)
    # 1 % of charge above the guard is half a unit; the feature is not normalised.
    assert len(seen) == record.steps and seen[0] == pytest.approx(0.5, abs=0.01)


def test_a_student_with_command_memory_sees_its_own_last_command(
        tmp_path: Path, monkeypatch) -> None:
    """With ``last_command`` the student is trained on the commands the flights sent, and
    ``ppo:PATH`` feeds back the policy's own previous command at evaluation."""
    from baselines.evaluate import evaluate
    from baselines.numpy_actor import NumpyActor

    text = TINY.format(obs_mode="sensors").replace(
        "  net_arch: [16]", "  net_arch: [16]\n  extras: [last_command, command_average]"
    ).replace("norm_obs_keys: [home_offset_m, drone_velocity_mps]",
              "norm_obs_keys: [home_offset_m, drone_velocity_mps, command_average]")
    model_path = imitate(_write(tmp_path, text), tmp_path / "out", progress=False)
    seen: list[np.ndarray] = []
    acted: list[np.ndarray] = []
    real_call = NumpyActor.__call__

    def spy(self, observation, *args, **kwargs):
        seen.append(np.asarray(observation["last_command"]).reshape(-1).copy())
        action = real_call(self, observation, *args, **kwargs)
        acted.append(np.asarray(action).reshape(-1).copy())
        return action

    monkeypatch.setattr(NumpyActor, "__call__", spy)
    (record,) = evaluate(f"ppo:{model_path}", "seed_straight", episodes=1, progress=False)
    assert len(seen) == record.steps
    np.testing.assert_array_equal(seen[0], np.zeros(4))
    # The command it sent, seen from the next step's heading (the yaw moves little in a step).
    for before, after in zip(acted[:-1], seen[1:], strict=True):
        np.testing.assert_allclose(after, before, atol=0.02)
    assert np.max(np.abs(np.stack(acted))) > 0.05  # it did command something


def test_unknown_optional_features_in_a_recipe_are_refused(tmp_path: Path) -> None:
    text = TINY.format(obs_mode="sensors").replace(
        "  net_arch: [16]", "  net_arch: [16]\n  extras: [wind]")
    with pytest.raises(ValueError, match=r"student.extras must be a list.*battery_reserve"):
        load_imitation_config(_write(tmp_path, text))


def test_the_aggregated_dataset_can_be_saved_and_read_back(tmp_path: Path) -> None:
    from baselines.imitate import load_dataset
    from uav_land_env.wrappers import LEARNER_LAYOUTS

    out = tmp_path / "out"
    imitate(_write(tmp_path, TINY.format(obs_mode="sensors")), out, progress=False,
            save_dataset=True)
    observations, labels, extra = load_dataset(out / "dataset.npz")
    record = json.loads((out / "imitate.json").read_text())
    n = record["history"][-1]["samples"]
    assert labels.shape == (n, 4) and np.all(np.isfinite(labels))
    assert set(observations) == set(LEARNER_LAYOUTS["sensors"])
    assert all(len(v) == n for v in observations.values())
    # Two iterations of 2 episodes truncated at 40 steps: 80 samples from each.
    assert np.bincount(extra["iteration"]).tolist() == [80, 80]
    assert "pad_distance_m" not in extra  # the loss is not weighted in this recipe
    assert not list(out.glob("*.tmp.npz"))


def test_relative_action_labels_are_the_teachers_command_less_the_reference(
        tmp_path: Path) -> None:
    """With ``action_reference`` the labels are relative: the teacher-flown first iteration
    gives, step for step, the absolute labels less the reference (horizontal only)."""
    from baselines.imitate import load_dataset

    # Long enough episodes for the tag to come into view (the reference is 0 before).
    base = TINY.format(obs_mode="sensors").replace("max_episode_steps: 40",
                                                   "max_episode_steps: 200")
    plain = tmp_path / "plain"
    imitate(_write(tmp_path, base), plain, progress=False, save_dataset=True)
    text = base.replace(
        "  net_arch: [16]", "  net_arch: [16]\n  extras: [action_reference]")
    relative = tmp_path / "relative"
    imitate(_write(tmp_path, text, "relative.yaml"), relative, progress=False,
            save_dataset=True)
    obs_a, labels_a, extra_a = load_dataset(plain / "dataset.npz")
    obs_r, labels_r, extra_r = load_dataset(relative / "dataset.npz")
    first = extra_a["iteration"] == 0  # flown by the teacher in both runs
    assert np.array_equal(first, extra_r["iteration"] == 0) and first.sum() == 400
    reference = obs_r["action_reference"][first]
    np.testing.assert_allclose(labels_r[first][:, :2] + reference, labels_a[first][:, :2],
                               atol=1e-5)
    np.testing.assert_array_equal(labels_r[first][:, 2:], labels_a[first][:, 2:])
    assert np.max(np.abs(reference)) > 0.1  # the rover's motion was in the reference


def test_teacher_overrides_change_the_teachers_settings(tmp_path: Path) -> None:
    from baselines.imitate import Episodes

    text = TINY.format(obs_mode="sensors").replace(
        "student:", "teacher: reference:fast_descent\nteacher_overrides:\n"
        "  mpc.position_weight: 28.0\nstudent:")
    config = load_imitation_config(_write(tmp_path, text))
    episodes = Episodes(config)
    episodes.env("seed_straight", {})
    teacher = episodes.teacher.config
    assert teacher.mpc.position_weight == 28.0
    assert teacher.guidance.descent_rate_per_m == 0.3  # the named teacher's own setting
    episodes.close()
    for block, message in [("teacher_overrides:\n  mpc.nope: 1.0\n", "teacher_overrides: "
                            "unknown reference policy setting 'mpc.nope'"),
                           ("teacher_overrides: [1]\n", "teacher_overrides must be a mapping")]:
        bad = _write(tmp_path, TINY.format(obs_mode="sensors").replace("student:",
                                                                      block + "student:"),
                     "bad.yaml")
        with pytest.raises(ValueError, match=message):
            load_imitation_config(bad)


def test_worker_processes_train_the_same_student(tmp_path: Path) -> None:
    # Two processes fly the episodes; the aggregated data, the fits and the selection are
    # the ones of a single process, so the weights and the history match.
    import torch
    from stable_baselines3 import PPO

    config = _write(tmp_path, TINY.format(obs_mode="sensors"))
    records = {}
    for workers in (1, 2):
        model = imitate(config, tmp_path / f"w{workers}", progress=False, workers=workers)
        records[workers] = json.loads((model.parent / "imitate.json").read_text())
        assert not (model.parent / ".student_weights.pt").exists()
    a = PPO.load(tmp_path / "w1" / "model.zip", device="cpu").policy.state_dict()
    b = PPO.load(tmp_path / "w2" / "model.zip", device="cpu").policy.state_dict()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    for one, two in zip(records[1]["history"], records[2]["history"], strict=True):
        for key in ("samples", "loss", "outcomes", "student_outcomes", "selection"):
            assert one[key] == two[key], key
    with pytest.raises(ValueError, match="workers"):
        imitate(config, tmp_path / "w0", progress=False, workers=0)


def test_the_student_dagger_flies_is_the_one_evaluation_loads(tmp_path: Path) -> None:
    """DAgger's student acts as ``--policy ppo:`` does, to the bit, after every change of
    its weights or statistics (the action is computed from a snapshot of both)."""
    import gymnasium as gym

    from baselines.policy_loading import load_ppo_policy
    from uav_land_env.wrappers import LearnerFeatures

    config = load_imitation_config(_write(tmp_path, TINY.format(obs_mode="sensors")))
    student = Student(config, seed=0)
    env = gym.make("MovingPadLanding-v0", obs_mode="sensors", scenario="seed_straight")
    rng = np.random.default_rng(0)
    for round_index in range(2):
        if round_index:  # change the weights and the statistics
            n = 256
            obs = _random_observations(student, rng, n)
            student.update_statistics(obs)
            student.fit(obs, rng.normal(size=(n, 4)).astype(np.float32), rng)
        folder = tmp_path / f"saved{round_index}"
        student.save(folder)
        policy = load_ppo_policy(folder, env)
        features = LearnerFeatures("sensors", env.unwrapped.config.sim.control_dt_s)
        raw, _ = env.reset(seed=round_index)
        start = True
        for _ in range(30):
            expected, _ = policy.predict(raw, episode_start=start, deterministic=True)
            start = False
            action = features.to_world(student.act(features(raw)))
            assert action.dtype == expected.dtype
            np.testing.assert_array_equal(action, expected)
            raw, *_ = env.step(action)
    env.close()


def test_a_snapshot_restores_the_student_exactly(tmp_path: Path) -> None:
    config = load_imitation_config(_write(tmp_path, TINY.format(obs_mode="sensors")))
    student = Student(config, seed=0)
    rng = np.random.default_rng(0)
    n = 256
    obs = _random_observations(student, rng, n)
    probe = {k: v[0] for k, v in obs.items()}
    student.update_statistics(obs)
    student.fit(obs, rng.normal(size=(n, 4)).astype(np.float32), rng)
    before = student.act(probe)
    saved = student.snapshot()
    student.update_statistics({k: 3.0 + v for k, v in obs.items()})  # both change
    student.fit(obs, rng.normal(size=(n, 4)).astype(np.float32), rng)
    assert not np.array_equal(student.act(probe), before)
    student.restore(saved)
    np.testing.assert_array_equal(student.act(probe), before)
    student.close()


FINAL_STAGE = TINY.format(obs_mode="sensors").replace(
    "dagger:\n  iterations: 2", "dagger:\n  iterations: 3").replace(
    "  episodes_per_scenario: 1\n",
    "  episodes_per_scenario: 1\n  final_candidates: 2\n  final_episodes_per_scenario: 2\n")


@pytest.mark.parametrize("workers", [1, 2])
def test_the_final_stage_reflies_the_best_iterations_and_keeps_its_pick(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, workers: int) -> None:
    """Scripted selection scores: the first stage ranks iterations 2, 0, 1 (so it would keep
    2, the last); the final stage re-flies 2 then 0 on its own seeds and finds 0 better, so
    ``model.zip`` must be iteration 0's student, not the last one's."""
    import torch
    from stable_baselines3 import PPO

    import baselines.imitate as imitate_module

    real_select = imitate_module._select
    first_stage = iter([0.5, 0.2, 0.9])      # iterations 0, 1, 2
    final_stage = iter([0.4, 0.6])           # candidates 2, then 0
    seeds: dict[bool, list[int]] = {False: [], True: []}

    def scripted(fly_all, config, seed, final=False):
        def recording(flights):
            seeds[final].extend(f.seed for f in flights)
            return fly_all(flights)

        result = real_select(recording, config, seed, final=final)
        result["mean_success"] = next(final_stage if final else first_stage)
        return result

    weights: dict[int, dict] = {}
    real_snapshot = Student.snapshot

    def recording_snapshot(self):
        snapshot = real_snapshot(self)
        weights[len(weights)] = {k: v.clone() for k, v in snapshot["policy"].items()}
        return snapshot

    monkeypatch.setattr(imitate_module, "_select", scripted)
    monkeypatch.setattr(Student, "snapshot", recording_snapshot)
    out = tmp_path / "out"
    imitate(_write(tmp_path, FINAL_STAGE), out, progress=False, workers=workers)
    record = json.loads((out / "imitate.json").read_text())
    final = record["final_selection"]
    assert [c["iteration"] for c in final["candidates"]] == [2, 0]
    assert final["selected_iteration"] == record["selected_iteration"] == 0
    assert [h["selected"] for h in record["history"]] == [True, False, True]
    assert all(len(c["selection"]["scenarios"]["seed_straight"]["outcomes"]) >= 1
               for c in final["candidates"])
    # The final stage flies 2 episodes per candidate, on seeds the first never flies.
    assert len(seeds[True]) == 4 and len(set(seeds[True])) == 2
    assert not set(seeds[True]) & set(seeds[False])
    saved = PPO.load(out / "model.zip", device="cpu").policy.state_dict()
    last = PPO.load(out / "final" / "model.zip", device="cpu").policy.state_dict()
    assert all(torch.equal(saved[k], weights[0][k]) for k in saved)
    assert not all(torch.equal(saved[k], last[k]) for k in saved)
    # Every candidate is kept for later evaluation, with its own weights.
    assert sorted(p.name for p in (out / "candidates").iterdir()) == ["iteration_00",
                                                                     "iteration_02"]
    kept = PPO.load(out / "candidates" / "iteration_02" / "model.zip",
                    device="cpu").policy.state_dict()
    assert all(torch.equal(kept[k], weights[2][k]) for k in kept)


@pytest.mark.parametrize("selection, message", [
    ("  episodes_per_scenario: 1\n  final_candidates: -1\n", "final_candidates"),
    ("  episodes_per_scenario: 1\n  final_candidates: 2\n  final_episodes_per_scenario: 101\n",
     "final_episodes_per_scenario"),
    ("  episodes_per_scenario: 200\n", "episodes_per_scenario"),
])
def test_bad_final_stage_settings_name_the_key(tmp_path: Path, selection: str,
                                               message: str) -> None:
    text = TINY.format(obs_mode="sensors").replace("  episodes_per_scenario: 1\n", selection)
    with pytest.raises(ValueError, match=message):
        load_imitation_config(_write(tmp_path, text))


def test_final_episodes_by_scenario_sets_each_scenarios_final_stage(tmp_path: Path) -> None:
    """Chosen scenarios get their own number of final episodes, on their own seed block;
    the per-iteration selection keeps its one count."""
    from baselines.imitate import _select

    text = TINY.format(obs_mode="sensors").replace(
        "  scenarios: [seed_straight]\n  episodes_per_scenario: 1\n",
        "  scenarios: [seed_straight, straight_10]\n  episodes_per_scenario: 1\n"
        "  final_candidates: 2\n  final_episodes_per_scenario: 2\n"
        "  final_episodes_by_scenario: {straight_10: 5}\n")
    config = load_imitation_config(_write(tmp_path, text))
    assert [config.final_episodes_of(s) for s in config.selection_scenarios] == [2, 5]
    flown: list = []

    def fly_all(flights):
        flown.extend(flights)
        # straight_10 crashes its last of 5 episodes; everything else lands at 1 cm.
        return [("crashed" if f.scenario == "straight_10" and i == len(flights) - 1
                 else "landed", 0.01, None, None, None) for i, f in enumerate(flights)]

    result = _select(fly_all, config, seed=0, final=True)
    assert [f.scenario for f in flown] == ["seed_straight"] * 2 + ["straight_10"] * 5
    assert len({f.seed for f in flown}) == 7
    assert result["scenarios"]["straight_10"] == {"success": 0.8,
                                                  "outcomes": {"landed": 4, "crashed": 1}}
    assert result["mean_success"] == pytest.approx(0.9)
    flown.clear()
    _select(fly_all, config, seed=0, final=False)
    assert [f.scenario for f in flown] == ["seed_straight", "straight_10"]


@pytest.mark.parametrize("by_scenario, message", [
    ("{circle: 5}", "circle"),  # not a selection scenario
    ("{seed_straight: 0}", "final_episodes_by_scenario.seed_straight"),
    ("[seed_straight]", "final_episodes_by_scenario must be a mapping"),
])
def test_bad_final_episodes_by_scenario_names_the_key(tmp_path: Path, by_scenario: str,
                                                      message: str) -> None:
    text = TINY.format(obs_mode="sensors").replace(
        "  episodes_per_scenario: 1\n",
        f"  episodes_per_scenario: 1\n  final_episodes_by_scenario: {by_scenario}\n")
    with pytest.raises(ValueError, match=message):
        load_imitation_config(_write(tmp_path, text))

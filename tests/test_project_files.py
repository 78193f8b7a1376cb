"""The files a user reads first: licence, citation, and the README's code that must run."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def _pyproject() -> dict:
    """``version`` and ``license`` of the [project] table (tomllib is Python 3.11+ only)."""
    text = (ROOT / "pyproject.toml").read_text()
    version = re.search(r'^version = "([^"]+)"', text, flags=re.M).group(1)
    # An SPDX string (setuptools >= 77), or the older table form.
    found = re.search(r'^license = (?:"([^"]+)"|\{ text = "([^"]+)" \})', text, flags=re.M)
    licence = found.group(1) or found.group(2)
    return {"version": version, "license": {"text": licence}}


def _python_blocks(markdown: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown, flags=re.S)


def test_the_licence_file_is_the_one_pyproject_declares() -> None:
    assert _pyproject()["license"]["text"] == "MIT"
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_the_citation_file_is_valid_and_matches_the_package() -> None:
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    for key in ("cff-version", "message", "title", "authors", "version", "license"):
        assert citation.get(key), key
    assert citation["version"] == _pyproject()["version"]
    assert citation["license"] == _pyproject()["license"]["text"]


def test_the_readme_reference_policy_snippet_runs_as_written() -> None:
    """The snippet is executed on its own, with no import added: it must carry its own."""
    blocks = [b for b in _python_blocks((ROOT / "README.md").read_text())
              if "ReferencePolicy.for_env" in b and "PPO(" not in b]
    assert blocks, "the README lost its reference-policy snippet"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102
    action = namespace["action"]
    assert namespace["env"].action_space.contains(action)
    namespace["env"].close()


def test_the_readme_vector_api_snippet_runs_as_written() -> None:
    blocks = [b for b in _python_blocks((ROOT / "README.md").read_text())
              if "gym.make_vec" in b]
    assert blocks, "the README lost its vector-API snippet"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102
    assert namespace["rewards"].shape == (2,)
    assert set(namespace["obs"]) and namespace["obs"]["drone_position_m"].shape == (2, 3)


def test_the_readme_add_a_scenario_example_loads_and_flies(tmp_path: Path) -> None:
    import gymnasium as gym

    import uav_land_env  # noqa: F401
    from uav_land_env import load_config

    text = (ROOT / "README.md").read_text()
    section = text.split("### Add a scenario", 1)[1]
    example = re.search(r"```yaml\n(.*?)```", section, flags=re.S).group(1)
    path = tmp_path / "my_scenario.yaml"
    path.write_text(example)
    config = load_config(str(path))
    assert config.rover.trajectory == "circle" and config.rover.circle_radius_m == 6.0
    assert config.wind.mean_speed_mps == 4.0
    env = gym.make("MovingPadLanding-v0", scenario=str(path))
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def _modules_after(code: str) -> set[str]:
    import subprocess
    import sys

    script = code + "\nimport sys, json\nprint(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.strip().splitlines()[-1]
    import json

    return set(json.loads(out))


def test_start_up_imports_nothing_heavy() -> None:
    """`import uav_land_env` and `uav-land --help` stay fast: they import neither SciPy's
    optimiser, matplotlib, torch nor stable-baselines3 (0.2-1 s each)."""
    heavy = {"scipy.optimize", "matplotlib", "torch", "stable_baselines3"}
    assert not heavy & _modules_after("import uav_land_env")
    helped = _modules_after(
        "from baselines.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert not heavy & helped
    # A command imports what it needs, and only that.
    assert "matplotlib" not in _modules_after(
        "from baselines.cli import build_parser\nbuild_parser('evaluate')")


def test_sim_and_sensors_share_the_pad_geometry_without_importing_each_other() -> None:
    """sim/ and sensors/ both read uav_land_env/pad_geometry.py; neither imports the other
    package for the pad's shapes."""
    sim = ROOT / "uav_land_env" / "sim"
    sensors = ROOT / "uav_land_env" / "sensors"
    def imports(path: Path, package: str) -> bool:
        return bool(re.search(rf"^\s*(from|import) {re.escape(package)}\b",
                              path.read_text(), flags=re.M))

    for path in sim.glob("*.py"):
        assert not imports(path, "uav_land_env.sensors"), path.name
    for path in sensors.glob("*.py"):
        assert not imports(path, "uav_land_env.sim"), path.name


def test_the_readme_torchrl_snippet_runs_as_written() -> None:
    """Run in a subprocess: importing TorchRL sets process-wide state (its gym backend) that
    must not leak into the other tests."""
    import importlib.util
    import subprocess
    import sys

    import pytest

    if importlib.util.find_spec("torchrl") is None:
        pytest.skip("TorchRL is in the dev extra")
    blocks = [b for b in _python_blocks((ROOT / "README.md").read_text()) if "GymEnv" in b]
    assert blocks, "the README lost its TorchRL snippet"
    check = ("\nassert rollout['next', 'is_success'].dtype == __import__('torch').bool"
             "\nassert rollout.batch_size[0] >= 1\nprint('ok')")
    result = subprocess.run([sys.executable, "-c", blocks[0] + check], capture_output=True,
                            text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("ok")


def test_the_readme_states_the_test_run_time_and_parallel_option() -> None:
    text = (ROOT / "README.md").read_text()
    quickstart = text.split("## Quickstart", 1)[1].split("## ", 1)[0]
    assert re.search(r"python -m pytest -q\s+# the tests: [\d.]+ min on 2 cores", quickstart)
    assert "-n 2" in quickstart

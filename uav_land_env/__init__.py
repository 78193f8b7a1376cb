"""MovingPadLanding-v0: vision-based quadrotor landing on a moving ground vehicle.

Importing the package registers the environment with Gymnasium::

    import gymnasium as gym
    import uav_land_env  # noqa: F401

    env = gym.make("MovingPadLanding-v0", scenario="seed_straight")
    envs = gym.make_vec("MovingPadLanding-v0", num_envs=16,
                        vectorization_mode="vector_entry_point")  # all in this process
"""

from gymnasium.envs.registration import register

from uav_land_env.config import EnvConfig, available_scenarios, load_config

ENV_ID = "MovingPadLanding-v0"

register(
    id=ENV_ID,
    entry_point="uav_land_env.env:MovingPadLandingEnv",
    vector_entry_point="uav_land_env.vector_env:MovingPadLandingVectorEnv",
    max_episode_steps=2400,
)

__all__ = ["ENV_ID", "EnvConfig", "available_scenarios", "load_config"]
__version__ = "0.1.0"

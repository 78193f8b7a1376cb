"""Short, runnable examples of using the benchmark (each is run by the test suite).

    python -m baselines.examples.custom_scenario
    python -m baselines.examples.evaluate_own_policy
    python -m baselines.examples.train_sb3 --timesteps 2048
    python -m baselines.examples.record_video --out runs/videos/example.mp4
"""

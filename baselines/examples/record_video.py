"""One seeded episode of the reference policy as an MP4 (onboard camera beside the chase
view), the same as ``uav-land video``.

    python -m baselines.examples.record_video [--out runs/videos/example.mp4] [--max-steps N]
"""

from __future__ import annotations

import argparse

from baselines.video import write_episode_video


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/videos/example.mp4")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--scenario", default="seed_straight")
    args = parser.parse_args(argv)
    summary = write_episode_video(args.scenario, 0, args.out, tag_source="geometric",
                                  max_steps=args.max_steps, chase_every=2)
    print(f"wrote {summary.path}: {summary.frames} frames, {summary.log.outcome}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

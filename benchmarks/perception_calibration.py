"""Fit the geometric tag model to the real detector, and report detection ranges.

1. Fit: ``--fit-views`` rendered views per height bin (0.3-12 m, offsets, tilts up to
   20 deg, yaws; seed 1) through the real OpenCV detector; per-tag detectability and
   noise gains fitted (``uav_land_env.sensors.calibration``) and written to
   ``configs/perception/geometric_tag_model.yaml``, the geometric sensor's defaults.
2. Validate on fresh views (seed 2): per tag and height bin, the rendered detector's
   detection rate next to the fitted geometric model's (its exact detection probability on
   the same views), and the bundle position error of each, against the reference claims
   (id 23 detected from 6-8 m, id 19 dominating below 2 m, no blind band from 8 m down).

Run:  python benchmarks/perception_calibration.py [--fit-views 400] [--check-views 300]
Writes configs/perception/geometric_tag_model.yaml, results/perception.md and
results/benchmarks/perception_calibration.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from _common import RESULTS_DIR, machine_facts  # noqa: E402

from uav_land_env.frames import rotation_z  # noqa: E402
from uav_land_env.sensors.calibration import (  # noqa: E402
    FITTED_MODEL_FILE,
    HEIGHT_BINS_M,
    PAD_TOP_M,
    fit_tag_model,
    sample_views,
    write_tag_model,
)
from uav_land_env.sensors.camera import CameraConfig  # noqa: E402
from uav_land_env.sensors.geometric_tags import GeometricTagSensor  # noqa: E402
from uav_land_env.sensors.tag_bundle import TagBundleConfig  # noqa: E402


def geometric_on_views(samples, model, seed: int):
    """Detection probabilities and position errors of the geometric model on the views."""
    camera, bundle = CameraConfig(), TagBundleConfig()
    sensor = GeometricTagSensor(camera, bundle, model)
    rng = np.random.default_rng(seed)
    probabilities, errors = [], []
    for body, R_world_body, rover_yaw in samples.poses:
        R_world_pad = rotation_z(rover_yaw)
        pad = np.array([0.0, 0.0, PAD_TOP_M])
        probabilities.append(sensor.detection_probability(body, R_world_body, pad, R_world_pad))
        block = sensor.measure(0.0, rng, body, R_world_body, R_world_body, pad, R_world_pad)
        if block["tag_visible"][0] > 0.5:
            errors.append(float(np.linalg.norm(block["tag_position_m"] - (pad - body))))
        else:
            errors.append(np.nan)
    return np.array(probabilities), np.array(errors)


def per_bin(samples, probabilities, geometric_errors):
    bins = list(zip(HEIGHT_BINS_M[:-1], HEIGHT_BINS_M[1:], strict=True))
    index = np.digitize(samples.height_m, HEIGHT_BINS_M[1:-1])
    table = []
    for b, (lo, hi) in enumerate(bins):
        rows = index == b
        entry = {"bin_m": [lo, hi], "views": int(rows.sum()), "tags": {}}
        for k, tag_id in enumerate(TagBundleConfig().tag_ids):
            entry["tags"][int(tag_id)] = {
                "render_rate": float(samples.detected[rows, k].mean()),
                "geometric_rate": float(probabilities[rows, k].mean()),
            }
        any_render = samples.pose_found[rows]
        entry["render_any_rate"] = float(samples.detected[rows].any(axis=1).mean())
        entry["geometric_any_rate"] = float(
            (1.0 - np.prod(1.0 - probabilities[rows], axis=1)).mean())
        render_err = samples.position_error_m[rows][any_render]
        geom_err = geometric_errors[rows]
        geom_err = geom_err[np.isfinite(geom_err)]
        entry["render_position_error_median_m"] = (
            float(np.median(render_err)) if render_err.size else None)
        entry["geometric_position_error_median_m"] = (
            float(np.median(geom_err)) if geom_err.size else None)
        table.append(entry)
    return table


def _pct(x):
    return "-" if x is None else f"{100 * x:.0f}"


def _cm(x):
    return "-" if x is None else f"{100 * x:.1f}"


def in_frame_rate(samples, tag_index: int, lo: float, hi: float) -> float:
    """Detection rate over the views where the whole tag is inside the frame."""
    rows = (samples.height_m >= lo) & (samples.height_m < hi) & samples.in_image[:, tag_index]
    return float(samples.detected[rows, tag_index].mean()) if rows.any() else float("nan")


def markdown(table, model, fit_stats, args, elapsed_s, samples) -> str:
    ids = [int(t) for t in TagBundleConfig().tag_ids]
    header = ["height above pad (m)", "views"]
    for tag_id in ids:
        header += [f"id {tag_id} render %", f"id {tag_id} geometric %"]
    header += ["any tag render / geometric %", "position error render / geometric (cm)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    worst = 0.0
    for entry in table:
        cells = [f"{entry['bin_m'][0]:g}-{entry['bin_m'][1]:g}", str(entry["views"])]
        for tag_id in ids:
            tag = entry["tags"][tag_id]
            worst = max(worst, abs(tag["render_rate"] - tag["geometric_rate"]))
            cells += [_pct(tag["render_rate"]), _pct(tag["geometric_rate"])]
        cells += [f"{_pct(entry['render_any_rate'])} / {_pct(entry['geometric_any_rate'])}",
                  f"{_cm(entry['render_position_error_median_m'])} / "
                  f"{_cm(entry['geometric_position_error_median_m'])}"]
        lines.append("| " + " | ".join(cells) + " |")
    claims = []
    rate = {(e["bin_m"][0], t): e["tags"][t]["render_rate"] for e in table for t in ids}
    claims.append(f"- id 23 from 6-8 m (reference: reliably detected): rendered detector "
                  f"{_pct(rate[(6.0, 23)])} % at 6-8 m, {_pct(rate[(8.0, 23)])} % at 8-10 m "
                  "over views that put the pad anywhere in (or partly out of) the frame; "
                  f"{_pct(in_frame_rate(samples, 0, 6.0, 8.0))} % at 6-8 m and "
                  f"{_pct(in_frame_rate(samples, 0, 8.0, 10.0))} % at 8-10 m when the whole "
                  "tag is in the frame.")
    low = [e for e in table if e["bin_m"][1] <= 2.0]
    claims.append("- id 19 below 2 m (reference: dominates the pose): detected in "
                  + ", ".join(f"{_pct(e['tags'][19]['render_rate'])} % at "
                              f"{e['bin_m'][0]:g}-{e['bin_m'][1]:g} m" for e in low)
                  + "; the detector fits the pose on the largest tags in view and drops tags "
                  "under 12 px while a larger one is seen, so below 0.5 m (where 23 and 11 "
                  "leave the 100 deg view) id 19 carries the pose.")
    blind = [e for e in table if e["bin_m"][1] <= 8.0 and e["render_any_rate"] < 0.5]
    claims.append("- no blind band from 8 m to touchdown: "
                  + ("none: some tag is found in at least half the views of every bin."
                     if not blind else "bins below 50 %: " + ", ".join(
                         f"{e['bin_m'][0]:g}-{e['bin_m'][1]:g} m" for e in blind)))
    fitted = "\n".join(
        f"| {name} | " + " | ".join(f"{v:g}" for v in getattr(model, name)) + " |"
        for name in ("min_edge_px", "edge_softness_px", "max_viewing_angle_rad",
                     "lateral_noise_gain", "depth_noise_gain", "yaw_noise_gain"))
    return (
        "# Perception: detection range of the rendered detector and the geometric model\n\n"
        f"`python benchmarks/perception_calibration.py --fit-views {args.fit_views} "
        f"--check-views {args.check_views}`. Views: camera 0.3-12 m above the pad, the pad "
        "anywhere in or up to 10 % beyond the frame, roll/pitch up to 20 deg, random yaws; "
        "640x480, 1.74 rad horizontal FOV; homography renderer, no image noise. "
        "Validation views (seed 2) are fresh: the fit (seed 1) never saw them.\n\n"
        + "\n".join(lines)
        + f"\n\nLargest per-tag, per-bin gap between the two detection rates: "
        f"{100 * worst:.1f} points.\n\n## Against the reference claims\n\n"
        + "\n".join(claims)
        + "\n\n## Fitted geometric model (ids 23, 11, 19)\n\n| parameter | 23 | 11 | 19 |\n"
        "|---|---|---|---|\n" + fitted
        + f"\n\nFit statistics: {json.dumps(fit_stats['tags'])}. Wall time "
        f"{elapsed_s:.0f} s.\n"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit-views", type=int, default=400, help="fit views per height bin")
    parser.add_argument("--check-views", type=int, default=300,
                        help="validation views per height bin")
    args = parser.parse_args()
    if args.fit_views < 10 or args.check_views < 10:
        parser.error("--fit-views and --check-views must be at least 10")
    start = time.perf_counter()
    fit_samples = sample_views(args.fit_views, seed=1, progress=True)
    model, stats = fit_tag_model(fit_samples)
    write_tag_model(
        model, FITTED_MODEL_FILE,
        "Geometric tag model fitted against the rendered OpenCV detector (ids 23, 11, 19).\n"
        f"Written by: python benchmarks/perception_calibration.py --fit-views "
        f"{args.fit_views} --check-views {args.check_views}\n"
        "These are the defaults of EnvConfig.tag_model; edit through overrides, not here.",
    )
    check = sample_views(args.check_views, seed=2, progress=True)
    probabilities, geometric_errors = geometric_on_views(check, model, seed=3)
    table = per_bin(check, probabilities, geometric_errors)
    elapsed = time.perf_counter() - start
    text = markdown(table, model, stats, args, elapsed, check)
    (RESULTS_DIR.parent / "perception.md").write_text(text)
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    (RESULTS_DIR / "perception_calibration.json").write_text(json.dumps(
        {"model": {k: v for k, v in model.__dict__.items()}, "fit": stats, "bins": table,
         "machine": machine_facts(), "args": vars(args)}, indent=2) + "\n")
    print(text)


if __name__ == "__main__":
    main()

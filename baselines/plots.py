"""The thesis's five reference plots of one episode, as PNG.

=============================  ===========================================================
file                           content
=============================  ===========================================================
Plot1_Trajectory.png           drone (coloured by mission phase) and landing point in the
                               x-y plane, start and touchdown marked; height over time
Plot2_VelocityTracking.png     drone vs rover velocity, east and north, over time
Plot3_LandingFunnel.png        allowed error (the funnel) vs actual error against height
                               above the pad, descent phases only
Plot4_FilterPerformance.png    rover GPS fixes vs EKF estimate vs truth (x, y), and the
                               EKF error with its 2-sigma band from the covariance
Plot5_TrackingErrors.png       horizontal error, estimated and true, from tag acquisition
                               to the end, phases shaded
=============================  ===========================================================

Example::

    from baselines.episode_log import record_episode
    from baselines.plots import make_reference_plots
    paths = make_reference_plots(record_episode("seed_straight", seed=0), "results/plots")

Command line: ``uav-land plots --scenario seed_straight --seed 0 --out results/plots`` (or
``--log PATH`` for a saved :class:`~baselines.episode_log.EpisodeLog`). Figures are drawn
on matplotlib's ``Figure`` with the Agg canvas, never through ``pyplot``, so importing
this module changes no global matplotlib state.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from baselines.arguments import check_output_file, check_output_folder
from baselines.episode_log import (
    EpisodeLog,
    add_episode_arguments,
    episode_arguments,
    record_episode,
)

DPI = 120
PLOT_NAMES = (
    "Plot1_Trajectory.png",
    "Plot2_VelocityTracking.png",
    "Plot3_LandingFunnel.png",
    "Plot4_FilterPerformance.png",
    "Plot5_TrackingErrors.png",
)
#: Mission phases of the reference policy, in flight order, with their plot colours.
PHASE_COLOURS = {
    "setup": "#9e9e9e",
    "takeoff": "#8c564b",
    "chase": "#ff7f0e",
    "track": "#1f77b4",
    "descend": "#2ca02c",
    "touchdown": "#d62728",
    "abort": "#000000",
}
#: The phases that steer on vision (tag) rather than on the rover EKF.
VISION_PHASES = ("track", "descend", "touchdown")
DESCENT_PHASES = ("descend", "touchdown")
_OTHER_COLOUR = "#bcbd22"
_ERROR_FLOOR_M = 1e-3  # log-scale floor of the tracking-error plot


def _colour(phase: str) -> str:
    return PHASE_COLOURS.get(phase, _OTHER_COLOUR)


def _phase_runs(phase: np.ndarray) -> list[tuple[str, int, int]]:
    """Contiguous runs ``(phase, first_row, last_row + 1)``."""
    if phase.size == 0:
        return []
    changes = np.flatnonzero(phase[1:] != phase[:-1]) + 1
    starts = np.concatenate([[0], changes])
    stops = np.concatenate([changes, [phase.size]])
    return [(str(phase[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def _title(log: EpisodeLog, what: str) -> str:
    result = log.outcome
    if log.touchdown_error_m is not None:
        result += f", touchdown error {100 * log.touchdown_error_m:.1f} cm"
    return f"{what}\n{log.scenario}, seed {log.seed}, {log.policy}: {result}"


def _shade_phases(ax: Axes, log: EpisodeLog, first_row: int = 0) -> list[Patch]:
    """Shade each phase's time span; returns legend handles for the phases shown."""
    if not has_telemetry(log):
        return []
    dt = log.control_dt_s
    shown: dict[str, Patch] = {}
    for name, start, stop in _phase_runs(log.phase[first_row:]):
        t0 = log.time_s[first_row + start]
        t1 = log.time_s[first_row + stop - 1] + dt
        ax.axvspan(t0, t1, color=_colour(name), alpha=0.12, linewidth=0)
        shown.setdefault(name, Patch(color=_colour(name), alpha=0.3, label=name))
    return list(shown.values())


def has_telemetry(log: EpisodeLog) -> bool:
    """Whether the log carries the reference policy's telemetry (phases, EKF, funnel).

    Other policies (PPO, random) log ``"n/a"`` phases and NaN estimates: their plots draw
    only the simulator truth and the commands, so no panel is empty and no legend lists a
    series that is not drawn."""
    return bool(np.any(log.phase != "n/a"))


def _finite(values: np.ndarray) -> bool:
    return bool(np.any(np.isfinite(values)))


def _no_data(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=11,
            color="0.3")


# ---------------------------------------------------------------------- the five plots
def plot_trajectory(log: EpisodeLog, fig: Figure) -> None:
    """Plot 1: x-y trajectories coloured by phase, and height over time."""
    ax_xy, ax_z = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    pad = log.landing_point_m
    ax_xy.plot(pad[:, 0], pad[:, 1], color="0.35", linestyle="--", linewidth=1.5,
               label="landing point (rover)")
    drone = log.drone_position_m
    labelled: set[str] = set()
    telemetry = has_telemetry(log)
    for name, start, stop in _phase_runs(log.phase):
        rows = slice(start, min(stop + 1, len(log)))  # +1 joins the runs up
        kind = "vision" if name in VISION_PHASES else "no vision"
        label = None if name in labelled else (f"drone: {name} ({kind})" if telemetry
                                               else "drone")
        labelled.add(name)
        ax_xy.plot(drone[rows, 0], drone[rows, 1], color=_colour(name), linewidth=2.0,
                   label=label)
    ax_xy.plot(*drone[0, :2], "o", color="k", markersize=7, label="drone start")
    ax_xy.plot(*pad[0, :2], "s", color="0.35", markersize=7, label="rover start")
    end_label = "touchdown" if log.outcome in ("landed", "landed_off_pad", "aborted",
                                                      "crashed") else "end"
    ax_xy.plot(*log.final_drone_position_m[:2], "*", color="#d62728", markersize=14,
               markeredgecolor="k", label=f"drone {end_label}")
    ax_xy.plot(*log.final_landing_point_m[:2], "x", color="k", markersize=9,
               label=f"landing point at {end_label}")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x, east (m)")
    ax_xy.set_ylabel("y, north (m)")
    ax_xy.set_title("Horizontal trajectory")
    ax_xy.grid(True, alpha=0.3)
    ax_xy.legend(fontsize=7, loc="best")

    handles = _shade_phases(ax_z, log)
    t = log.time_s
    (drone_line,) = ax_z.plot(t, drone[:, 2], color="k", linewidth=1.5,
                              label="drone height (body centre)")
    (pad_line,) = ax_z.plot(t, pad[:, 2], color="0.35", linestyle="--", linewidth=1.2,
                            label="pad top")
    ax_z.set_xlabel("time (s)")
    ax_z.set_ylabel("height above ground (m)")
    ax_z.set_title("Height")
    ax_z.grid(True, alpha=0.3)
    ax_z.legend(handles=[drone_line, pad_line, *handles], fontsize=7, loc="best")
    fig.suptitle(_title(log, "Trajectory: drone vs landing point"))


def plot_velocity_tracking(log: EpisodeLog, fig: Figure) -> None:
    """Plot 2: drone velocity vs rover velocity (truth), east and north, over time."""
    axes = fig.subplots(2, 1, sharex=True)
    t = log.time_s
    for index, (ax, axis_name) in enumerate(zip(axes, ("east", "north"), strict=True)):
        handles = _shade_phases(ax, log)
        lines = [
            ax.plot(t, log.drone_velocity_mps[:, index], color="#1f77b4", linewidth=1.6,
                    label="drone (truth)")[0],
            ax.plot(t, log.rover_velocity_mps[:, index], color="k", linestyle="--",
                    linewidth=1.4, label="rover (truth)")[0],
        ]
        if _finite(log.tag_velocity_mps[:, index]):  # the reference's estimate only
            lines.append(ax.plot(t, log.tag_velocity_mps[:, index], color="#ff7f0e",
                                 linestyle=":", linewidth=1.4,
                                 label="rover (policy's estimate, fed forward)")[0])
        lines.append(ax.plot(t, log.action[:, index], color="#9467bd", linewidth=0.8,
                             alpha=0.7, label="drone command")[0])
        ax.set_ylabel(f"v {axis_name} (m/s)")
        ax.set_title(f"{axis_name.capitalize()} velocity")
        ax.grid(True, alpha=0.3)
        ax.legend(handles=[*lines, *handles], fontsize=7, loc="best", ncol=2)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(_title(log, "Velocity tracking: drone vs rover"))


def plot_landing_funnel(log: EpisodeLog, fig: Figure) -> None:
    """Plot 3: the funnel (allowed error) and the actual errors against height, descent."""
    ax = fig.subplots()
    if not has_telemetry(log):
        _plot_true_approach(log, ax)
        return
    descent = np.isin(log.phase, DESCENT_PHASES)
    height = log.height_above_pad_m[descent]
    if not descent.any():
        _no_data(ax, "no descent phase in this episode")
    else:
        order = np.argsort(height)
        allowed = log.allowed_error_m[descent]
        ax.fill_betweenx(height[order], 0.0, allowed[order], color="#2ca02c", alpha=0.15,
                         label="allowed error (funnel)")
        ax.plot(allowed[order], height[order], color="#2ca02c", linewidth=2.0)
        ax.plot(log.aim_error_m[descent], height, ".", color="#1f77b4", markersize=4,
                label="aim error (estimated, what the funnel checks)")
        ax.plot(log.horizontal_error_m[descent], height, color="#ff7f0e", linewidth=1.2,
                label="horizontal error (estimated)")
        ax.plot(log.true_horizontal_error_m[descent], height, color="k", linewidth=1.2,
                linestyle="--", label="horizontal error (truth)")
        ax.set_xlim(left=0.0)
        ax.set_ylim(bottom=0.0)
    ax.set_xlabel("horizontal error (m)")
    ax.set_ylabel("height above pad (m)")
    ax.grid(True, alpha=0.3)
    if descent.any():
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(_title(log, "Landing funnel (descend and touchdown phases)"))


#: Height above the pad below which a policy without a funnel has its approach drawn.
APPROACH_HEIGHT_M = 3.0


def _plot_true_approach(log: EpisodeLog, ax: Axes) -> None:
    """Plot 3 for a policy with no funnel: the true horizontal error against the true
    height of the body above the pad top, over the last approach below
    :data:`APPROACH_HEIGHT_M` (from the last time the drone was above it)."""
    height = log.drone_position_m[:, 2] - log.landing_point_m[:, 2]
    above = np.flatnonzero(height > APPROACH_HEIGHT_M)
    first = int(above[-1]) + 1 if above.size else 0
    rows = slice(first, None)
    if first >= len(log):
        _no_data(ax, f"the drone ended above {APPROACH_HEIGHT_M:g} m over the pad")
    else:
        ax.plot(log.true_horizontal_error_m[rows], height[rows], color="k", linewidth=1.2,
                label="horizontal error (truth)")
        ax.plot(log.true_horizontal_error_m[first], height[first], "o", color="k",
                markersize=5, label=f"start of the approach below {APPROACH_HEIGHT_M:g} m")
        ax.set_xlim(left=0.0)
        ax.set_ylim(bottom=min(0.0, float(np.nanmin(height[rows]))))
        ax.legend(fontsize=8, loc="best")
    ax.set_xlabel("horizontal error (m)")
    ax.set_ylabel("body height above the pad top (m)")
    ax.grid(True, alpha=0.3)
    ax.figure.suptitle(_title(log, "Final approach (this policy keeps no landing funnel)"))


def plot_filter_performance(log: EpisodeLog, fig: Figure) -> None:
    """Plot 4: GPS fixes vs rover EKF vs truth, and the EKF error with 2 sigma."""
    axes = fig.subplots(2, 2, sharex=True)
    t = log.time_s
    fixes = ~np.isnan(log.gps_fix_m[:, 0])
    ekf = _finite(log.ekf_state[:, :2])
    for index, axis_name in enumerate(("x", "y")):
        ax = axes[0, index]
        ax.plot(t[fixes], log.gps_fix_m[fixes, index], ".", color="0.5", markersize=4,
                label="GPS fix")
        ax.plot(t, log.rover_position_m[:, index], color="k", linewidth=1.4, label="truth")
        if ekf:
            ax.plot(t, log.ekf_state[:, index], color="#1f77b4", linewidth=1.4,
                    label="EKF estimate")
        if _finite(log.tag_filter_position_m[:, index]):
            ax.plot(t, log.tag_filter_position_m[:, index], color="#2ca02c", linewidth=1.0,
                    linestyle=":", label="tag filter (vision)")
        ax.set_ylabel(f"rover {axis_name} (m)")
        ax.set_title(f"Rover position, {axis_name}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")

        ax = axes[1, index]
        if ekf:
            error = log.ekf_state[:, index] - log.rover_position_m[:, index]
            two_sigma = 2.0 * np.sqrt(log.ekf_covariance_diag[:, index])
            ax.fill_between(t, -two_sigma, two_sigma, color="#1f77b4", alpha=0.2,
                            label="±2σ (EKF covariance)")
            ax.plot(t, error, color="#1f77b4", linewidth=1.2, label="EKF error")
        ax.plot(t[fixes], log.gps_fix_m[fixes, index] - log.rover_position_m[fixes, index],
                ".", color="0.5", markersize=3, label="GPS fix error")
        # Vision fixes the rover in the autopilot's drifting frame: the EKF follows the
        # drift once the tag is in view.
        drift = log.drone_estimated_position_m[:, index] - log.drone_position_m[:, index]
        ax.plot(t, drift, color="#9467bd", linewidth=1.0, linestyle="--",
                label="autopilot position drift")
        ax.axhline(0.0, color="k", linewidth=0.8)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"error in {axis_name} (m)")
        ax.set_title(f"EKF error, {axis_name}" if ekf else f"GPS error, {axis_name}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(_title(log, "Rover EKF: GPS vs estimate vs truth" if ekf else
                        "Rover GPS vs truth (this policy keeps no EKF)"))


def plot_tracking_errors(log: EpisodeLog, fig: Figure) -> None:
    """Plot 5: horizontal error (estimated and true) from tag acquisition to the end."""
    ax = fig.subplots()
    first = log.tag_acquired_index
    if first is None:
        _no_data(ax, "the tag was never seen in this episode")
        handles: list = []
    else:
        handles = _shade_phases(ax, log, first)
        rows = slice(first, None)
        t = log.time_s[rows]
        phase_handles, handles = handles, []
        if _finite(log.horizontal_error_m[rows]):
            handles.append(ax.plot(t, np.maximum(log.horizontal_error_m[rows], _ERROR_FLOOR_M),
                                   color="#ff7f0e", linewidth=1.4,
                                   label="estimated (policy)")[0])
        handles.append(ax.plot(t, np.maximum(log.true_horizontal_error_m[rows],
                                             _ERROR_FLOOR_M),
                               color="k", linewidth=1.2, linestyle="--", label="true")[0])
        if _finite(log.allowed_error_m[rows]):
            handles.append(ax.plot(t, log.allowed_error_m[rows], color="#2ca02c",
                                   linewidth=1.0, linestyle=":",
                                   label="allowed error (funnel)")[0])
        handles += phase_handles
        if log.touchdown_error_m is not None:
            handles.append(ax.axhline(max(log.touchdown_error_m, _ERROR_FLOOR_M),
                                      color="#d62728", linewidth=0.8,
                                      label="touchdown error"))
        ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("horizontal error to the landing point (m)")
    ax.grid(True, which="both", alpha=0.3)
    if handles:
        ax.legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(_title(log, "Tracking error from tag acquisition to the end"))


_PLOTTERS: dict[str, tuple[Callable[[EpisodeLog, Figure], None], tuple[float, float]]] = {
    PLOT_NAMES[0]: (plot_trajectory, (12.0, 5.5)),
    PLOT_NAMES[1]: (plot_velocity_tracking, (10.0, 7.0)),
    PLOT_NAMES[2]: (plot_landing_funnel, (8.0, 6.5)),
    PLOT_NAMES[3]: (plot_filter_performance, (12.0, 7.5)),
    PLOT_NAMES[4]: (plot_tracking_errors, (10.0, 5.5)),
}


def make_reference_plots(log: EpisodeLog, out_dir: str | Path) -> list[Path]:
    """Write the five reference plots of ``log`` into ``out_dir`` (created); their paths."""
    if not isinstance(log, EpisodeLog):
        raise TypeError(f"log must be an EpisodeLog, got {type(log).__name__}")
    out_dir = check_output_folder(out_dir, "plot folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, (plotter, size_in) in _PLOTTERS.items():
        fig = Figure(figsize=size_in, dpi=DPI, layout="constrained")
        plotter(log, fig)
        path = out_dir / name
        fig.savefig(path, dpi=DPI)
        paths.append(path)
    return paths


# ---------------------------------------------------------------------- command line
def add_plots_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``uav-land plots``."""
    parser.add_argument("--log", default=None,
                        help="a saved episode log (.npz); without it one episode is recorded "
                        "(and saved as OUT/episode.npz)")
    add_episode_arguments(parser, tag_source="geometric")
    parser.add_argument("--policy", default="reference",
                        help="reference (default; with its telemetry: EKF, funnel, phases), "
                        "random or ppo:PATH of an agent trained on sensors observations")
    parser.add_argument("--out", default="runs/plots",
                        help="output folder (default: runs/plots)")


def _checked_outputs(out_dir: Path, records: bool) -> Path:
    """``out_dir``, checked (with every file it will get) before an episode is recorded."""
    check_output_folder(out_dir)
    names = [*PLOT_NAMES, *(("episode.npz", "episode.json") if records else ())]
    for name in names:
        check_output_file(out_dir / name, "output file")
    return out_dir


def run_plots(args: argparse.Namespace) -> int:
    """``uav-land plots``: 0 on success, 2 (with a message) on bad input."""
    def fail(message: str) -> int:
        print(f"uav-land plots: error: {message}", file=sys.stderr)
        return 2

    try:
        out_dir = _checked_outputs(Path(args.out), records=args.log is None)
    except ValueError as error:
        return fail(str(error))
    try:
        if args.log is not None:
            given = [f"--{name.replace('_', '-')}" for name in ("scenario", "seed", "max_steps")
                     if getattr(args, name) is not None]
            if args.policy != "reference":
                given.append("--policy")
            if given:
                return fail(f"--log reads a recorded episode; {', '.join(given)} would record "
                            "a new one: give one or the other")
            log = EpisodeLog.load(args.log)
        else:
            scenario, seed = episode_arguments(args)
            log = record_episode(scenario, seed, policy=args.policy,
                                 tag_source=args.tag_source, max_steps=args.max_steps)
            log.save(out_dir / "episode.npz")
        paths = make_reference_plots(log, out_dir)
    except (ValueError, TypeError) as error:
        return fail(str(error))
    print(f"{log.scenario} seed {log.seed}: {log.outcome} after {len(log)} steps")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0

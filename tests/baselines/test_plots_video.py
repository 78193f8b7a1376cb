"""Tests of the episode log, the five reference plots and the episode video."""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import pytest
from matplotlib.figure import Figure

from baselines.episode_log import (
    STOPPED,
    EpisodeLog,
    record_episode,
    row_fields,
)
from baselines.plots import (
    DESCENT_PHASES,
    PLOT_NAMES,
    add_plots_arguments,
    make_reference_plots,
    plot_landing_funnel,
    run_plots,
)
from baselines.video import add_video_arguments, record_video, run_video

SHORT_STEPS = 120


@pytest.fixture(scope="module")
def short_log() -> EpisodeLog:
    return record_episode("seed_straight", seed=0, max_steps=SHORT_STEPS)


@pytest.fixture(scope="module")
def landing_log() -> EpisodeLog:
    return record_episode("seed_straight", seed=0)


def assert_logs_equal(a: EpisodeLog, b: EpisodeLog) -> None:
    assert a.metadata() == b.metadata()
    for name in (*row_fields(), "final_drone_position_m", "final_landing_point_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def parse(add_arguments, argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(argv)


# ---------------------------------------------------------------------- episode log
def test_short_log_is_cut_at_max_steps_with_aligned_rows(short_log: EpisodeLog) -> None:
    assert len(short_log) == SHORT_STEPS
    assert short_log.outcome == STOPPED and not short_log.success
    np.testing.assert_allclose(np.diff(short_log.time_s), short_log.control_dt_s)
    assert short_log.time_s[0] == 0.0
    assert short_log.drone_position_m.shape == (SHORT_STEPS, 3)
    assert short_log.ekf_state.shape == short_log.ekf_covariance_diag.shape == (SHORT_STEPS, 5)
    assert short_log.action.shape == (SHORT_STEPS, 4)
    assert short_log.phase[0] == "setup"
    # GPS arrives at a few Hz: some rows hold a fix, the others NaN.
    fixes = ~np.isnan(short_log.gps_fix_m[:, 0])
    assert 0 < fixes.sum() < SHORT_STEPS
    # The landing point sits on the pad, on the rover.
    np.testing.assert_allclose(short_log.landing_point_m[:, :2], short_log.rover_position_m)


def test_max_steps_cuts_the_same_episode_short(short_log: EpisodeLog,
                                               landing_log: EpisodeLog) -> None:
    for name in ("drone_position_m", "rover_position_m", "action", "ekf_state"):
        np.testing.assert_array_equal(getattr(short_log, name),
                                      getattr(landing_log, name)[:SHORT_STEPS], err_msg=name)


def test_save_load_round_trip(short_log: EpisodeLog, tmp_path: Path) -> None:
    path = short_log.save(tmp_path / "logs" / "episode.npz")
    assert path.is_file() and path.with_suffix(".json").is_file()
    assert_logs_equal(EpisodeLog.load(path), short_log)
    # The archive is enough on its own.
    path.with_suffix(".json").unlink()
    assert_logs_equal(EpisodeLog.load(path), short_log)


def test_log_path_errors_name_the_path(short_log: EpisodeLog, tmp_path: Path) -> None:
    missing = tmp_path / "nothing.npz"
    with pytest.raises(ValueError, match=r"nothing\.npz.*does not exist"):
        EpisodeLog.load(missing)
    with pytest.raises(ValueError, match=r"episode\.txt.*must end in \.npz"):
        short_log.save(tmp_path / "episode.txt")
    garbage = tmp_path / "garbage.npz"
    garbage.write_text("not an archive")
    with pytest.raises(ValueError, match=r"garbage\.npz.*not a readable"):
        EpisodeLog.load(garbage)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match=r"other\.npz.*lacks"):
        EpisodeLog.load(other)


def test_bad_episode_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown scenario 'no_such_scenario'"):
        record_episode("no_such_scenario", seed=0, max_steps=5)
    with pytest.raises(ValueError, match="seed must be a non-negative integer"):
        record_episode("seed_straight", seed=-1)
    with pytest.raises(ValueError, match="max_steps must be a positive integer"):
        record_episode("seed_straight", seed=0, max_steps=0)


# ---------------------------------------------------------------------- plots
def test_landing_log_ends_on_the_pad(landing_log: EpisodeLog) -> None:
    assert landing_log.outcome == "landed"
    assert landing_log.touchdown_error_m < 0.05
    final = landing_log.final_drone_position_m - landing_log.final_landing_point_m
    assert np.hypot(*final[:2]) < 0.05
    assert landing_log.tag_acquired_index is not None


def test_make_reference_plots_writes_five_images(landing_log: EpisodeLog,
                                                 tmp_path: Path) -> None:
    paths = make_reference_plots(landing_log, tmp_path / "plots")
    assert [p.name for p in paths] == list(PLOT_NAMES)
    for path in paths:
        image = cv2.imread(str(path))
        assert image is not None, path
        assert image.shape[0] > 400 and image.shape[1] > 600, path
        # Not blank: many colours and real contrast.
        assert image.std() > 20.0, path
        packed = image.astype(np.int32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.int32)
        assert np.unique(packed).size > 200, path


def test_short_episode_plots_without_descent(short_log: EpisodeLog, tmp_path: Path) -> None:
    # 6 s: no descent yet, so the funnel panel says so instead of failing.
    assert not np.isin(short_log.phase, DESCENT_PHASES).any()
    paths = make_reference_plots(short_log, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_funnel_plot_holds_the_descent(landing_log: EpisodeLog) -> None:
    descent = np.isin(landing_log.phase, DESCENT_PHASES)
    assert descent.sum() > 100  # ~11 s of descent at 20 Hz
    height = landing_log.height_above_pad_m[descent]
    assert height.max() > 3.0 and height.min() < 0.5
    fig = Figure()
    plot_landing_funnel(landing_log, fig)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    truth = lines["horizontal error (truth)"]
    np.testing.assert_allclose(truth.get_xdata(),
                               landing_log.true_horizontal_error_m[descent])
    np.testing.assert_allclose(truth.get_ydata(), height)
    # The reference policy stays inside its funnel on the way down.
    allowed = landing_log.allowed_error_m[descent]
    assert np.all(landing_log.aim_error_m[descent] < allowed)


def test_run_plots_from_a_saved_log(short_log: EpisodeLog, tmp_path: Path,
                                    capsys: pytest.CaptureFixture) -> None:
    log_path = short_log.save(tmp_path / "episode.npz")
    args = parse(add_plots_arguments, ["--log", str(log_path), "--out", str(tmp_path / "p")])
    assert run_plots(args) == 0
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == sorted(PLOT_NAMES)
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--log", "{tmp}/missing.npz"], "missing.npz' does not exist"),
        (["--scenario", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
        (["--log", "{tmp}/x.npz", "--seed", "3"], "give one or the other"),
        (["--log", "{tmp}/x.npz", "--policy", "random"], "give one or the other"),
        (["--policy", "ppo:{tmp}/none.zip"], "none.zip"),
    ],
)
def test_run_plots_bad_input_exits_2(argv: list[str], message: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture) -> None:
    argv = [a.format(tmp=tmp_path) for a in argv] + ["--out", str(tmp_path / "out")]
    assert run_plots(parse(add_plots_arguments, argv)) == 2
    error = capsys.readouterr().err
    assert error.startswith("uav-land plots: error:") and message in error


def test_run_plots_records_a_random_policy_episode(tmp_path: Path) -> None:
    argv = ["--policy", "random", "--max-steps", "30", "--out", str(tmp_path / "random")]
    assert run_plots(parse(add_plots_arguments, argv)) == 0
    assert EpisodeLog.load(tmp_path / "random" / "episode.npz").policy == "random"
    assert sorted(p.name for p in (tmp_path / "random").iterdir()) == sorted(
        [*PLOT_NAMES, "episode.json", "episode.npz"])


def test_make_reference_plots_refuses_a_file_as_folder(landing_log: EpisodeLog,
                                                       tmp_path: Path) -> None:
    a_file = tmp_path / "file.png"
    a_file.write_bytes(b"")
    with pytest.raises(ValueError, match="file.png' exists and is not a folder"):
        make_reference_plots(landing_log, a_file)


# ---------------------------------------------------------------------- video
def test_record_video_writes_a_readable_mp4(tmp_path: Path) -> None:
    steps, fps, hold_s = 40, 20, 0.5
    path = record_video("seed_straight", 0, tmp_path / "videos" / "landing.mp4",
                        max_steps=steps, fps=fps, chase_every=4, end_hold_s=hold_s)
    assert path == tmp_path / "videos" / "landing.mp4"
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened()
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    # One frame per step, the final observation, and the held end frame.
    assert len(frames) == steps + 1 + round(hold_s * fps)
    assert frames[0].shape == (480, 1280, 3)  # camera 640x480 beside chase 640x480
    assert all(f.std() > 10.0 for f in frames[::10])
    assert path.stat().st_size < 2_000_000
    # H.264 (what browsers and GitHub play), not OpenCV's MPEG-4 Part 2.
    assert _mp4_codec(path) == "avc1"


def _mp4_codec(path: Path) -> str:
    """The sample-entry fourcc of the MP4's video track (``avc1`` = H.264, ``mp4v`` = Part 2),
    read from the file's own boxes so no decoder decides."""
    data = path.read_bytes()
    for fourcc in (b"avc1", b"mp4v", b"hev1", b"vp09"):
        index = data.find(b"stsd")
        if index >= 0 and data.find(fourcc, index, index + 64) >= 0:
            return fourcc.decode()
    return "unknown"


def test_without_imageio_ffmpeg_the_writer_falls_back_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from baselines import mp4_writer

    monkeypatch.setattr(mp4_writer, "h264_available", lambda: False)
    with pytest.warns(UserWarning, match=r"uav-land-bench\[video\]"):
        writer = mp4_writer.Mp4Writer(tmp_path / "x.mp4", (64, 48), 20.0)
    with writer:
        for _ in range(3):
            writer.write(np.zeros((48, 64, 3), np.uint8))
    assert writer.codec == mp4_writer.MPEG4_PART2 and _mp4_codec(tmp_path / "x.mp4") == "mp4v"
    with pytest.raises(ValueError, match="must be even"):
        mp4_writer.Mp4Writer(tmp_path / "y.mp4", (63, 48), 20.0)


def test_record_video_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"clip\.avi' must end in \.mp4"):
        record_video("seed_straight", 0, tmp_path / "clip.avi", max_steps=2)
    with pytest.raises(ValueError, match="fps must be an integer"):
        record_video("seed_straight", 0, tmp_path / "clip.mp4", fps=0, max_steps=2)
    with pytest.raises(ValueError, match="unknown scenario"):
        record_video("no_such_scenario", 0, tmp_path / "clip.mp4", max_steps=2)
    assert not (tmp_path / "clip.mp4").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "no_such_scenario", "--out", "{tmp}/v.mp4"], "unknown scenario"),
        (["--out", "{tmp}/v.gif"], "must end in .mp4"),
    ],
)
def test_run_video_bad_input_exits_2(argv: list[str], message: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture) -> None:
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert run_video(parse(add_video_arguments, argv)) == 2
    error = capsys.readouterr().err
    assert error.startswith("uav-land video: error:") and message in error


def test_video_of_a_ppo_agent_with_a_progress_bar(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("stable_baselines3")
    model = Path(__file__).resolve().parents[2] / "results" / "models" / "ppo_sensors"
    out = tmp_path / "ppo.mp4"
    args = parse(add_video_arguments, ["--policy", f"ppo:{model}", "--max-steps", "6",
                                       "--tag-source", "geometric", "--chase-every", "6",
                                       "--out", str(out)])
    assert run_video(args) == 0
    captured = capsys.readouterr()
    assert "video seed_straight seed 0:" in captured.err and "0/6 [" in captured.err
    assert f"wrote {out}" in captured.out and out.stat().st_size > 0
    # A state agent cannot fly from the camera env's observation: a clear error, exit 2.
    state = model.parent / "ppo_state"
    args = parse(add_video_arguments, ["--policy", f"ppo:{state}", "--max-steps", "2",
                                       "--no-progress", "--out", str(tmp_path / "s.mp4")])
    assert run_video(args) == 2
    assert "obs_mode='state'" in capsys.readouterr().err


def _drawn_legend_entries(figure) -> list[tuple[str, bool]]:
    """(label, drawn with finite data) for every legend entry of every axes."""
    from matplotlib.lines import Line2D

    entries = []
    for ax in figure.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        for handle, text in zip(legend.legend_handles, legend.get_texts(), strict=True):
            label = text.get_text()
            source = next((line for line in ax.get_lines() if line.get_label() == label), None)
            if isinstance(handle, Line2D) and source is not None:
                drawn = bool(np.isfinite(np.asarray(source.get_ydata(), float)).any())
            else:
                drawn = True  # patches: phase shading, filled bands
            entries.append((label, drawn))
    return entries


def test_ppo_plots_draw_only_what_the_policy_has(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from matplotlib.figure import Figure

    from baselines.plots import _PLOTTERS, has_telemetry

    model = Path(__file__).resolve().parents[2] / "results" / "models" / "ppo_sensors"
    log = record_episode("seed_straight", 0, policy=f"ppo:{model}", tag_source="geometric")
    assert log.outcome == "landed" and not has_telemetry(log)
    texts = []
    for name, (plotter, size_in) in _PLOTTERS.items():
        figure = Figure(figsize=size_in)
        plotter(log, figure)
        entries = _drawn_legend_entries(figure)
        assert entries, name
        assert all(drawn for _, drawn in entries), (name, entries)
        labels = [label for label, _ in entries]
        assert not any("n/a" in label or "EKF" in label or "funnel" in label
                       for label in labels), (name, labels)
        texts += [t.get_text() for ax in figure.axes for t in ax.texts]
        texts.append(figure._suptitle.get_text())
    assert not any("no descent phase" in t for t in texts)
    assert any("keeps no EKF" in t for t in texts)
    assert any("keeps no landing funnel" in t for t in texts)

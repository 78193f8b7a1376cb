"""Tests of the mission behaviour tree, driven by scripted :class:`MissionContext` inputs.

Each test sets the tree's inputs the way the reference policy would and checks, tick by
tick, which leaves ran (``controllers.mission.tick``) and which phase the tree chose.
"""

from __future__ import annotations

import py_trees
import pytest

from controllers.mission import MissionConfig, MissionContext, create_mission_tree, tick

CONFIG = MissionConfig()  # target 4 m, tag_loss_timeout 2 s, vision_timeout 0.5 s
GUARDS = ["IsBatteryHealthy", "SetupOffboard", "Takeoff", "IsTagVisible"]
TRACK_LEAVES = [*GUARDS, "VisionActiveMonitor"]
CHASE_LEAVES = [*GUARDS, "SearchChase"]
TOUCHDOWN_LEAVES = [*TRACK_LEAVES, "DisarmAndLand"]
ABORT_LEAVES = ["IsBatteryHealthy", "AbortMission"]


def airborne_tree(tag_age_s: float = 60.0) -> tuple[MissionContext, py_trees.behaviour.Behaviour]:
    """A tree that has taken off (armed, OFFBOARD, at the target altitude) and ticked once."""
    context = MissionContext(armed=True, offboard=True, altitude_m=CONFIG.target_altitude_m,
                             tag_age_s=tag_age_s)
    tree = create_mission_tree(context, CONFIG)
    tick(tree)
    assert context.took_off
    return context, tree


def tracking_tree() -> tuple[MissionContext, py_trees.behaviour.Behaviour]:
    """An airborne tree with an active vision track (tag seen now, not yet stable)."""
    context, tree = airborne_tree(tag_age_s=0.0)
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "track" and context.vision_active
    return context, tree


# -- setup and takeoff ---------------------------------------------------------------------
def test_disarmed_runs_only_setup_offboard() -> None:
    context = MissionContext()
    tree = create_mission_tree(context, CONFIG)
    for _ in range(3):
        assert tick(tree) == ["IsBatteryHealthy", "SetupOffboard"]
        assert context.phase == "setup"
    # Armed but not yet in OFFBOARD is still setup.
    context.armed = True
    assert tick(tree) == ["IsBatteryHealthy", "SetupOffboard"]
    assert context.phase == "setup"
    assert not context.took_off


def test_armed_offboard_at_low_altitude_takes_off() -> None:
    context = MissionContext(armed=True, offboard=True, altitude_m=0.2)
    tree = create_mission_tree(context, CONFIG)
    assert tick(tree) == ["IsBatteryHealthy", "SetupOffboard", "Takeoff"]
    assert context.phase == "takeoff"
    assert not context.took_off
    # 0.31 m short of the 4 m target is outside the 0.3 m tolerance: still climbing.
    context.altitude_m = 3.69
    assert tick(tree) == ["IsBatteryHealthy", "SetupOffboard", "Takeoff"]
    assert context.phase == "takeoff"
    assert not context.took_off


def test_reaching_the_target_altitude_latches_took_off() -> None:
    context = MissionContext(armed=True, offboard=True, altitude_m=0.2)
    tree = create_mission_tree(context, CONFIG)
    tick(tree)
    context.altitude_m = 3.75  # within 0.3 m of 4 m
    assert tick(tree) == CHASE_LEAVES  # no tag yet: search
    assert context.took_off
    assert context.phase == "chase"
    # A dip far below the target (a descent, a gust) never returns to the takeoff phase.
    for altitude_m in (2.0, 0.5, 5.0):
        context.altitude_m = altitude_m
        leaves = tick(tree)
        assert leaves == CHASE_LEAVES
        assert context.phase == "chase"
        assert context.took_off


# -- vision: acquire, lose, chase, re-acquire ----------------------------------------------
def test_tag_seen_after_takeoff_tracks() -> None:
    context, tree = airborne_tree(tag_age_s=0.0)
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "track"
    assert context.vision_active
    assert not context.landing


def test_short_tag_loss_keeps_tracking() -> None:
    context, tree = tracking_tree()
    # 1.0 s and exactly 2.0 s are within tag_loss_timeout_s (2 s) of an active track.
    for tag_age_s in (1.0, 2.0):
        context.tag_age_s = tag_age_s
        assert tick(tree) == TRACK_LEAVES
        assert context.phase == "track"
        assert context.vision_active


def test_tag_lost_beyond_the_timeout_chases_and_reacquires() -> None:
    context, tree = tracking_tree()
    context.tag_age_s = 2.5  # > tag_loss_timeout_s = 2 s
    assert tick(tree) == CHASE_LEAVES
    assert context.phase == "chase"
    assert not context.vision_active
    # The same age keeps the chase (the track is gone, so vision_timeout applies now).
    context.tag_age_s = 1.0
    assert tick(tree) == CHASE_LEAVES
    assert context.phase == "chase"
    # A detection 0.3 s old (< vision_timeout_s = 0.5 s) re-acquires.
    context.tag_age_s = 0.3
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "track"
    assert context.vision_active


@pytest.mark.parametrize("tag_age_s, acquires", [(1.0, False), (0.51, False), (0.5, True)])
def test_acquisition_needs_a_detection_within_the_vision_timeout(
    tag_age_s: float, acquires: bool
) -> None:
    context, tree = airborne_tree(tag_age_s=60.0)
    assert context.phase == "chase"
    context.tag_age_s = tag_age_s
    leaves = tick(tree)
    assert ("VisionActiveMonitor" in leaves) is acquires
    assert context.phase == ("track" if acquires else "chase")
    assert context.vision_active is acquires


# -- landing -------------------------------------------------------------------------------
def test_landing_starts_after_stable_tracking() -> None:
    context, tree = tracking_tree()
    context.tracking_stable_s = 0.95  # < landing_stable_time_s = 1 s
    tick(tree)
    assert context.phase == "track"
    assert not context.landing
    context.tracking_stable_s = 1.0
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "descend"
    assert context.landing
    # Landing is latched while the track lasts: a wobble out of the funnel keeps descending.
    context.tracking_stable_s = 0.0
    tick(tree)
    assert context.phase == "descend"


def test_tag_loss_during_descent_cancels_the_landing() -> None:
    context, tree = tracking_tree()
    context.tracking_stable_s = 1.0
    tick(tree)
    assert context.phase == "descend"
    context.tracking_stable_s = 0.0
    context.tag_age_s = 2.5
    assert tick(tree) == CHASE_LEAVES
    assert context.phase == "chase"
    assert not context.landing
    # Re-acquired: tracking again, not descending, until stable once more.
    context.tag_age_s = 0.0
    tick(tree)
    assert context.phase == "track"


def descending_tree() -> tuple[MissionContext, py_trees.behaviour.Behaviour]:
    context, tree = tracking_tree()
    context.tracking_stable_s = CONFIG.landing_stable_time_s
    tick(tree)
    assert context.phase == "descend"
    return context, tree


def test_touchdown_ready_commits_the_touchdown() -> None:
    context, tree = descending_tree()
    context.touchdown_ready = True
    assert tick(tree) == TOUCHDOWN_LEAVES
    assert context.phase == "touchdown"
    assert context.touchdown


def test_touchdown_ready_before_landing_does_not_commit() -> None:
    context, tree = tracking_tree()
    context.touchdown_ready = True  # low and centred, but landing has not started
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "track"
    assert not context.touchdown


def test_committed_touchdown_survives_a_growing_tag_age() -> None:
    context, tree = descending_tree()
    context.touchdown_ready = True
    tick(tree)
    # Near the pad the camera loses the tag and the criteria stop holding: still committed.
    context.touchdown_ready = False
    for tag_age_s in (0.5, 2.5, 10.0, 60.0):
        context.tag_age_s = tag_age_s
        assert tick(tree) == TOUCHDOWN_LEAVES
        assert context.phase == "touchdown"


def test_touchdown_lost_revokes_the_commitment_back_to_descend() -> None:
    context, tree = descending_tree()
    context.touchdown_ready = True
    tick(tree)
    assert context.phase == "touchdown"
    context.touchdown_ready = False
    context.touchdown_lost = True
    context.tag_age_s = 0.4  # the policy flags touchdown_lost after 0.3 s without the tag
    assert tick(tree) == TRACK_LEAVES
    assert context.phase == "descend"
    assert not context.touchdown
    assert context.landing
    # Once seen again and ready, it commits again.
    context.touchdown_lost = False
    context.tag_age_s = 0.0
    context.touchdown_ready = True
    assert tick(tree) == TOUCHDOWN_LEAVES
    assert context.phase == "touchdown"


def test_touchdown_lost_with_a_long_tag_loss_falls_back_to_chase() -> None:
    context, tree = descending_tree()
    context.touchdown_ready = True
    tick(tree)
    context.touchdown_ready = False
    context.touchdown_lost = True
    context.tag_age_s = 3.0  # beyond tag_loss_timeout too
    # IsTagVisible still passes (committed), the monitor revokes and fails: chase.
    assert tick(tree) == [*TRACK_LEAVES, "SearchChase"]
    assert context.phase == "chase"
    assert not (context.touchdown or context.landing or context.vision_active)


# -- battery failsafe ----------------------------------------------------------------------
def test_battery_above_the_failsafe_keeps_flying() -> None:
    context, tree = tracking_tree()
    context.battery_soc = 0.16
    assert tick(tree) == TRACK_LEAVES
    assert not context.abort


@pytest.mark.parametrize("phase_setup", ["chase", "track", "touchdown"])
def test_low_battery_aborts_and_stays_aborted(phase_setup: str) -> None:
    if phase_setup == "chase":
        context, tree = airborne_tree()
    elif phase_setup == "track":
        context, tree = tracking_tree()
    else:
        context, tree = descending_tree()
        context.touchdown_ready = True
        tick(tree)
    assert context.phase == phase_setup
    context.battery_soc = 0.15  # exactly the 15 % failsafe
    assert tick(tree) == ABORT_LEAVES
    assert context.phase == "abort"
    assert context.abort
    # The reading recovers (voltage sag gone) and the tag is in view: the abort is latched.
    context.battery_soc = 0.9
    context.tag_age_s = 0.0
    for _ in range(3):
        assert tick(tree) == ABORT_LEAVES
        assert context.phase == "abort"


# -- independence --------------------------------------------------------------------------
def test_two_trees_do_not_share_state() -> None:
    blackboard_before = dict(py_trees.blackboard.Blackboard.storage)
    first = MissionContext(armed=True, offboard=True, altitude_m=4.0, tag_age_s=60.0)
    second = MissionContext(armed=True, offboard=True, altitude_m=4.0, tag_age_s=0.0)
    first_tree = create_mission_tree(first, CONFIG)
    second_tree = create_mission_tree(second, CONFIG)
    for _ in range(2):
        assert tick(first_tree) == CHASE_LEAVES
        assert tick(second_tree) == TRACK_LEAVES
    assert (first.phase, second.phase) == ("chase", "track")
    second.tracking_stable_s = 1.0
    tick(second_tree)
    first.battery_soc = 0.05
    tick(first_tree)
    tick(second_tree)
    assert (first.phase, second.phase) == ("abort", "descend")
    assert not second.abort and not first.landing
    # A third tree starts from scratch.
    third = MissionContext()
    assert tick(create_mission_tree(third, CONFIG)) == ["IsBatteryHealthy", "SetupOffboard"]
    assert third.phase == "setup"
    # Nothing went through py_trees' global blackboard.
    assert dict(py_trees.blackboard.Blackboard.storage) == blackboard_before


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("target_altitude_m", 0.5, r"mission\.target_altitude_m must be in \[1, 25\], got 0\.5"),
        ("battery_failsafe_soc", 1.5, r"mission\.battery_failsafe_soc must be in \[0, 1\]"),
        ("tag_loss_timeout_s", 0.0, r"mission\.tag_loss_timeout_s must be in \(0, inf\]"),
        ("vision_timeout_s", -1.0, r"mission\.vision_timeout_s"),
        ("landing_stable_time_s", 61.0, r"mission\.landing_stable_time_s must be in \[0, 60\]"),
    ],
)
def test_mission_config_rejects_bad_values(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MissionConfig(**{field: value})


def test_low_battery_aborts_even_during_takeoff():
    context = MissionContext(armed=True, offboard=True, altitude_m=1.0, battery_soc=0.05)
    tree = create_mission_tree(context, CONFIG)
    assert tick(tree) == ABORT_LEAVES
    assert context.phase == "abort" and context.abort

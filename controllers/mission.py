"""Mission logic of the reference policy: a reactive py_trees behaviour tree.

The tree is the reference system's (``SEED_NOTES.md``, "Mission logic") with two changes:
landing starts by itself once vision tracking has been stable for
``landing_stable_time_s`` (the seed waited for a manual service call), and the touchdown
is a final committed descent (the seed switched PX4 to LAND; here the environment's
touchdown detector ends the episode when the feet settle on the pad).

Shape (guards ahead of tasks, re-evaluated every tick, as in py_trees' eternal guard)::

    Mission (Selector, memory=False)
        ├── Healthy (Sequence, memory=False)
        │   ├── IsBatteryHealthy     battery > 15 % (a failure latches the abort), guarding
        │   │                        every phase, take-off included
        │   ├── SetupOffboard        armed and OFFBOARD?           else RUNNING
        │   ├── Takeoff              |z - target| < 0.3 m, latched else RUNNING
        │   └── TrackOrSearch (Selector, memory=False)
        │       ├── Vision (Sequence, memory=False)
        │       │   ├── IsTagVisible         seen within vision_timeout, or within
        │       │   │                        tag_loss_timeout while vision is active
        │       │   ├── VisionActiveMonitor  FAILURE after tag_loss_timeout; SUCCESS once
        │       │   │                        the touchdown criteria hold (until the tag is
        │       │   │                        lost before contact); else RUNNING (track,
        │       │   │                        then funnel descent)
        │       │   └── DisarmAndLand        committed final descent, RUNNING
        │       └── SearchChase          GPS chase toward the EKF's rover, RUNNING
        └── AbortMission             return to launch and land, RUNNING

State lives in a :class:`MissionContext` owned by one policy slot, never in py_trees'
global blackboard, so policy instances (and batch slots) cannot leak into each other.
Each leaf writes ``context.phase``, which selects the guidance law.
"""

from __future__ import annotations

from dataclasses import dataclass

import py_trees
from py_trees.common import Status

from uav_land_env.validation import check_positive, check_range

PHASES = ("setup", "takeoff", "chase", "track", "descend", "touchdown", "abort")


@dataclass(frozen=True)
class MissionConfig:
    """Mission parameters (reference values)."""

    target_altitude_m: float = 4.0
    takeoff_tolerance_m: float = 0.3
    battery_failsafe_soc: float = 0.15
    tag_loss_timeout_s: float = 2.0
    vision_timeout_s: float = 0.5
    landing_stable_time_s: float = 1.0

    def __post_init__(self) -> None:
        check_range("mission.target_altitude_m", self.target_altitude_m, 1.0, 25.0)
        check_positive("mission.takeoff_tolerance_m", self.takeoff_tolerance_m)
        check_range("mission.battery_failsafe_soc", self.battery_failsafe_soc, 0.0, 1.0)
        check_positive("mission.tag_loss_timeout_s", self.tag_loss_timeout_s)
        check_positive("mission.vision_timeout_s", self.vision_timeout_s)
        check_range("mission.landing_stable_time_s", self.landing_stable_time_s, 0.0, 60.0)


@dataclass
class MissionContext:
    """What the tree reads (inputs, refreshed every tick) and writes (``phase``, latches).

    Inputs: ``armed``, ``offboard``, ``altitude_m`` (estimated, above home),
    ``battery_soc``, ``tag_age_s`` (time since the last detection), ``tracking_stable_s``
    (time the vision error has stayed inside the funnel), ``touchdown_ready`` (the
    reference's touchdown criteria hold now), ``touchdown_lost`` (the tag has been out of
    view during the committed touchdown for too long, still clear of the pad).
    """

    armed: bool = False
    offboard: bool = False
    altitude_m: float = 0.0
    battery_soc: float = 1.0
    tag_age_s: float = 60.0
    tracking_stable_s: float = 0.0
    touchdown_ready: bool = False
    touchdown_lost: bool = False
    # written by the tree
    phase: str = "setup"
    took_off: bool = False
    vision_active: bool = False
    landing: bool = False
    touchdown: bool = False
    abort: bool = False


class _Leaf(py_trees.behaviour.Behaviour):
    def __init__(self, name: str, context: MissionContext, config: MissionConfig) -> None:
        super().__init__(name)
        self.context = context
        self.config = config


class SetupOffboard(_Leaf):
    """SUCCESS once armed in OFFBOARD; until then RUNNING (the stream of setpoints arms it)."""

    def update(self) -> Status:
        c = self.context
        if c.armed and c.offboard:
            return Status.SUCCESS
        c.phase = "setup"
        return Status.RUNNING


class Takeoff(_Leaf):
    """Climb to the target altitude; SUCCESS within tolerance, latched for the mission."""

    def update(self) -> Status:
        c = self.context
        if c.took_off or abs(c.altitude_m - self.config.target_altitude_m) < (
            self.config.takeoff_tolerance_m
        ):
            c.took_off = True
            return Status.SUCCESS
        c.phase = "takeoff"
        return Status.RUNNING


class IsBatteryHealthy(_Leaf):
    """SUCCESS while the battery is above the failsafe; a failure latches the abort."""

    def update(self) -> Status:
        c = self.context
        if c.abort or c.battery_soc <= self.config.battery_failsafe_soc:
            c.abort = True
            return Status.FAILURE
        return Status.SUCCESS


class IsTagVisible(_Leaf):
    """Tag seen recently enough: within ``vision_timeout`` to acquire, within
    ``tag_loss_timeout`` to keep an active track; always during the committed touchdown."""

    def update(self) -> Status:
        c = self.context
        if c.touchdown:
            return Status.SUCCESS
        limit = self.config.tag_loss_timeout_s if c.vision_active else self.config.vision_timeout_s
        return Status.SUCCESS if c.tag_age_s <= limit else Status.FAILURE


class VisionActiveMonitor(_Leaf):
    """Vision tracking and funnel descent; FAILURE after a tag loss longer than
    ``tag_loss_timeout``, SUCCESS when the touchdown criteria hold."""

    def update(self) -> Status:
        c = self.context
        if c.touchdown and c.touchdown_lost:
            # The committed touchdown lost the tag before contact (the rover braked or
            # turned under it): take the commitment back and re-acquire from the funnel.
            c.touchdown = False
        if c.touchdown or (c.landing and c.touchdown_ready):
            c.touchdown = True
            return Status.SUCCESS
        if c.tag_age_s > self.config.tag_loss_timeout_s:
            c.vision_active = False
            c.landing = False
            return Status.FAILURE
        c.vision_active = True
        if not c.landing and c.tracking_stable_s >= self.config.landing_stable_time_s:
            c.landing = True
        c.phase = "descend" if c.landing else "track"
        return Status.RUNNING


class DisarmAndLand(_Leaf):
    """The committed final descent onto the pad (RUNNING until the episode ends)."""

    def update(self) -> Status:
        self.context.phase = "touchdown"
        return Status.RUNNING


class SearchChase(_Leaf):
    """GPS chase toward the rover at the target altitude until the tag is seen."""

    def update(self) -> Status:
        c = self.context
        c.vision_active = False
        c.landing = False
        c.phase = "chase"
        return Status.RUNNING


class AbortMission(_Leaf):
    """Return to launch and land there."""

    def update(self) -> Status:
        self.context.phase = "abort"
        return Status.RUNNING


def create_mission_tree(
    context: MissionContext, config: MissionConfig | None = None
) -> py_trees.behaviour.Behaviour:
    """Build the mission tree around ``context`` (one tree per policy slot)."""
    config = config or MissionConfig()

    def leaf(cls: type[_Leaf]) -> _Leaf:
        return cls(cls.__name__, context, config)

    vision = py_trees.composites.Sequence(
        "Vision", memory=False,
        children=[leaf(IsTagVisible), leaf(VisionActiveMonitor), leaf(DisarmAndLand)],
    )
    track_or_search = py_trees.composites.Selector(
        "TrackOrSearch", memory=False, children=[vision, leaf(SearchChase)]
    )
    healthy = py_trees.composites.Sequence(
        "Healthy", memory=False,
        children=[leaf(IsBatteryHealthy), leaf(SetupOffboard), leaf(Takeoff), track_or_search],
    )
    return py_trees.composites.Selector(
        "Mission", memory=False, children=[healthy, leaf(AbortMission)]
    )


def tick(tree: py_trees.behaviour.Behaviour) -> list[str]:
    """Tick once; return the names of the leaves that ran (for logs and tests)."""
    tree.tick_once()
    # Composites invalidate the children they did not reach, so the leaves with a valid
    # status are exactly those ticked this time.
    return [
        node.name for node in tree.iterate()
        if not node.children and node.status != Status.INVALID
    ]

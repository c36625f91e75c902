"""The swarm agent of one airship: what it knows of the others, and what it asks of its autopilot.

There is no coordinator. Every airship runs one ``SwarmAgent`` beside its autopilot; the agent sees
only what arrives from the others (their published `MemberState`, their liveliness, the swarm
mission) and writes setpoints into its own autopilot through the interface the control core exposes
(`Autopilot.set_mode`, `update_setpoint`, `set_mission`, `set_current_item`). The agent is pure: it
imports no zenoh, pymavlink or asyncio and reads no clock; its host hands it the time. Two hosts
run it: the live autopilot process (swarm/mesh.py delivers the mesh's messages) and the fast batch
loop (which delivers every agent's state to the others in-process).

**The swarm mission** is replicated, versioned, newest wins: ``(version, origin sysid)`` orders two
missions, an upload on any airship bumps the version past every one seen. Versions are 64-bit
serial numbers (RFC 1982): they wrap from 2^64-1 to 0 and are compared modulo 2^64, so no version a
peer publishes (2^64-1 included) makes the next one unrepresentable, and one far "ahead" (more than
2^63) is older, not newest for good. A mission uploaded here that another airship's supersedes is
reported to this airship's ground station (a warning), which would otherwise never know. A mission says whether
the task is running (``active``) and from which item it started. Who changed what is read off the
autopilot: a new mission object there is an upload from its ground station; a mode change the agent
did not make is the ground station's, MISSION starts the swarm task, any other mode takes this
airship out of the task (it says so, and publishes ``mission_seq = LEFT``) until the next start.

**Membership** is the live members: a liveliness token seen, and a state heard within
``SWM_STALE`` seconds (the second guard, for a frozen peer whose token outlives it by a lease). A
state from an airship without a token (a foreign id), one older than the last heard (a stale
frame), or this airship's own id echoed back is dropped and counted. So is a state judged against
this airship's own clock and the sender's history: stamped more than ``FUTURE_TOLERANCE_S`` ahead of
this airship's sim time (a state from 1e15 s would otherwise make every later real one stale), or
farther from the sender's last state than an airship flies in the time between (a forged leader
400 m off). The state heard before the last is kept, so a stray that passed both checks is
replaced by the next real state rather than blocking it; a member's only state so far is replaced
by a next one far from it (either may be the stray; the third decides); a member's history begins
again when this airship's own clock goes back (a restarted world). A target report stamped ahead
of this airship's clock is dropped too (it would freeze the target's acceleration estimate).

**Formation.** The leader is the lowest live system id: deterministic, so every member agrees
without a vote once their views agree. The leader flies the mission itself (MISSION mode); every
follower holds its slot (FOLLOW mode) behind its own leader in the chain from
`swarm.formation.formation_slots`, recomputed from the live members at every step, so slots
re-form for the survivors of a loss. A follower's swarm progress mirrors the leader's published
item; a successor takes the lead at that item. Progress is monotone across leadership: for
``SWM_STALE`` after this airship gains members (a member joins or returns, or this airship's own
steps resume after a freeze), a leader takes the highest item any member publishes before it leads
on, and a follower does not go back an item because its leader changed.

**Boids and RPSO** ask for a ground velocity (VELOCITY mode) toward the current swarm item, which
advances when the swarm centre (the mean of the live members' positions) is inside the item's
radius and has spent its hold time there; each member takes the highest item any member published,
so the swarm moves on together.

**Separation** (swarm/separation.py) sits under all three: after the controller has made its
choice, the layer checks the velocity it asks for (in FOLLOW, MISSION or TARGET, where the autopilot
flies its own guidance, the airship's own velocity) against every neighbour the mesh reports, and
every member it has lost (kept as a ghost drifting with the wind from its last state). When that
velocity would close on one faster than the barrier allows, the layer flies the nearest velocity
that does not, in VELOCITY mode, and the controller's own mode and setpoint wait (they are kept,
not flown) until the barrier lets them through again. It acts only while the swarm task runs.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Sequence
from dataclasses import astuple, dataclass, replace

import numpy as np

from autopilot.core import (
    Autopilot,
    FlightMode,
    FollowSetpoint,
    InnerLoop,
    Measurement,
    TargetSetpoint,
    VelocitySetpoint,
)
from autopilot.guidance import (
    TARGET_LIMIT_DISTANCE_M,
    path_distance_m,
    slot_position,
)
from autopilot.mission import HOVER_COMMANDS, MissionCommand, MissionItem
from sim_bridge.kinematic import DEFAULT_PARAMS as KINEMATIC_PARAMS
from swarm.boids import DEFAULT_PARAMS as BOIDS_PARAMS
from swarm.boids import BoidsParams, boids_agent_velocity, leg_goal
from swarm.formation import CourseFilter, Shape, formation_slots, frame_symmetry_rad
from swarm.rpso import DEFAULT_PARAMS as RPSO_PARAMS
from swarm.rpso import RpsoMemory, RpsoParams, rpso_agent_step
from swarm.separation import DEFAULT_PARAMS as SEPARATION_PARAMS
from swarm.separation import Neighbour, WayRound, ghost_neighbours, separation_velocity
from swarm.types import MemberState, SwarmGoal

IDLE = -1  # mission_seq of a member with no running swarm task
LEFT = -2  # mission_seq of a member its ground station took out of the task
MAX_SYSID = 255
STALE_DEFAULT_S = 1.5
RANGE_DEFAULT_M = 20_000.0  # SWM_RANGE: the swarm's operating area, a radius about home
VERSION_MODULUS = 1 << 64  # mission versions are 64-bit serial numbers (RFC 1982)
# Every member steps on frames of the same world, so a member's state is stamped at most a few
# frames ahead of this airship's own sim time (more only when this one is starved); a state stamped
# further ahead is not of this world's present.
FUTURE_TOLERANCE_S = 2.0
# The fastest an airship moves over the ground: NOAMAY's top airspeed 15 m/s (sim_bridge/noamay.py)
# plus 15 m/s of wind, beyond which it is not flown; a state implying more is not the sender's.
PLAUSIBLE_SPEED_MPS = 30.0
PLAUSIBLE_SLACK_M = 2.0  # and this much besides, for a state stamped at the same time as the last


class SwarmController(enum.Enum):
    FORMATION = "formation"  # leader/follower: SFKC over the SMC (the paper's section IV)
    BOIDS = "boids"  # Reynolds' flocking with the goal as a fictional member
    RPSO = "rpso"  # robotic particle swarm optimisation, fitness of distance and entropy


class SwarmTask(enum.Enum):
    """What a started swarm mission asks of the swarm (the paper's two tasks)."""

    MISSION = 0  # fly the mission's items: waypoints, hover points
    TARGET = 1  # track the ground target the mesh reports (its latest `receive_target`)


class Role(enum.Enum):
    IDLE = "idle"  # no swarm task running
    LEADER = "leader"
    FOLLOWER = "follower"
    MEMBER = "member"  # Boids or RPSO: every member is alike
    LEFT = "left"  # taken out of the task by its ground station


@dataclass(frozen=True, slots=True)
class SwarmMission:
    """The swarm's mission as replicated over the mesh."""

    version: int
    origin_sysid: int
    items: tuple[MissionItem, ...]
    active: bool = False  # the task is running
    start_seq: int = 0  # the item it was started at
    task: SwarmTask = SwarmTask.MISSION

    def supersedes(self, other: SwarmMission | None) -> bool:
        """Newer than ``other``: a later version in serial-number order (RFC 1982, modulo 2^64),
        the higher origin at the same version (or at exactly half the circle apart)."""
        if other is None:
            return True
        ahead = (self.version - other.version) % VERSION_MODULUS
        if ahead in (0, VERSION_MODULUS // 2):
            return self.origin_sysid > other.origin_sysid
        return ahead < VERSION_MODULUS // 2


@dataclass(frozen=True, slots=True)
class AgentConfig:
    controller: SwarmController = SwarmController.FORMATION
    shape_index: int = 0  # swarm.formation.Shape in declaration order (the SWM_SHAPE parameter)
    spacing_m: float = 30.0  # SWM_SPACING
    altitude_step_m: float = 0.0  # SWM_ALT_STEP: formation member k (0 = leader) flies k steps up
    stale_after_s: float = STALE_DEFAULT_S  # SWM_STALE (also: a target report this old is lost)
    republish_s: float = 1.0  # the mission is published again this often (late joiners get it)
    range_m: float = RANGE_DEFAULT_M  # SWM_RANGE: a message placing anything farther is refused
    state_period_s: float = 0.1  # 1 / SWM_STATE_HZ: a member publishes its state this often
    near_m: float = 0.0  # SWM_NEAR: farther members are heard once a second (0: all at full rate)
    boids: BoidsParams = BOIDS_PARAMS  # BOID_*: the Boids law's weights and limits
    rpso: RpsoParams = RPSO_PARAMS  # RPSO_*: the RPSO law's coefficients

    @property
    def shape(self) -> Shape:
        """The formation's shape (an index past the last shape takes the last)."""
        return list(Shape)[min(self.shape_index, len(Shape) - 1)]

    @classmethod
    def from_params(cls, controller: SwarmController, params) -> AgentConfig:
        return cls(controller, int(params["SWM_SHAPE"]), params["SWM_SPACING"],
                   params["SWM_ALT_STEP"], params["SWM_STALE"], range_m=params["SWM_RANGE"],
                   state_period_s=1.0 / params["SWM_STATE_HZ"], near_m=params["SWM_NEAR"],
                   boids=params.boids_params(),
                   rpso=params.rpso_params())  # fmt: skip


@dataclass
class AgentStats:
    states: int = 0
    dropped_own: int = 0
    dropped_foreign: int = 0  # no liveliness token for that id, or an id out of range
    dropped_stale: int = 0  # older than the last state heard from that member
    dropped_future: int = 0  # stamped beyond this airship's own sim time (FUTURE_TOLERANCE_S)
    dropped_implausible: int = 0  # farther from the member's last state than an airship flies
    unconfirmed_replaced: int = 0  # a member's only state so far replaced by one far from it
    dropped_future_targets: int = 0  # target reports stamped beyond this airship's sim time
    missions: int = 0
    dropped_missions: int = 0  # not newer than the one held
    losses: int = 0
    leader_changes: int = 0
    separation_steps: int = 0  # steps in which the separation layer flew instead of the controller


@dataclass(frozen=True, slots=True)
class AgentOutput:
    state: MemberState  # to publish
    mission: SwarmMission | None  # to publish now (new, or the periodic repeat), else None
    mission_changed: bool  # the autopilot's mission was replaced from the mesh (mirror it)
    texts: tuple[str, ...]  # for STATUSTEXT
    role: Role
    leader_sysid: int  # the formation leader (0: none)
    error_m: float  # follower: distance to its slot; NaN otherwise
    frame_rad: float = math.nan  # follower: the direction its formation faces (slot frame)
    warnings: tuple[str, ...] = ()  # for STATUSTEXT at warning severity (an upload superseded)


@dataclass(slots=True)
class _Heard:
    state: MemberState
    received_s: float
    before: MemberState | None = None  # the state accepted before it


# Time constant (s) of the low-pass on the target's acceleration, differenced from its reported
# velocities. Long enough that a walker's pace noise (an Ornstein-Uhlenbeck speed, whose raw
# difference over 0.1 s is mostly noise) averages out, short beside the 6 s the airships take to
# fly a new velocity, which is what the estimate is fed forward over (swarm/boids.py, t_ff_s).
TARGET_ACCEL_TIME_CONSTANT_S = 2.0


# Below this needed air speed (m/s) a separation spell's velocity is flown with the nose turned
# toward the wind (autopilot VELOCITY, VelocitySetpoint.nose_wind_below_mps), instead of the
# autopilot's GDN_VEL_NOSE (3 m/s) the controllers' own velocities fly with. The part of a slow
# air velocity across the wind, which a wind-facing nose gives up, is what opens a pair, and the
# barrier counts on the nose coming round to it (swarm/separation.py, "The nose"): with 3 m/s here
# RPSO on the target (moderate turbulence, seed 4) came to 13.1 m, with 1.5 m/s or 0 to 15.6 m.
# Not 0: the Boids target flock brakes for a target's stop inside separation spells, and with 0
# its error over the stop (seeds 1-4, t = 110-150 s) was 11.2 m against 7.4 m with 1.5 m/s. A
# formation member flies the barrier with 0: its cells measured worse with the wind-facing nose
# (seeds 1-4: route followers 4.11 m off their slots against 3.97 m, target leader 19.07 m against
# 18.68 m), and its spells are short breaks from its own law's mode.
SEPARATION_NOSE_WIND_MPS = 1.5


@dataclass(slots=True)
class TargetTrack:
    """The target's ground acceleration (m/s^2), estimated from its reported velocities: their
    difference between reports over the time between them (the reports' own times: the world's
    sim time), low-passed at ``time_constant_s``. The filter's step is each gap between reports, so
    the estimate does not depend on the report rate. Reports received at the same time are
    differenced together with the next later one; after a gap longer than the staleness
    timeout the estimate starts again from zero."""

    time_constant_s: float = TARGET_ACCEL_TIME_CONSTANT_S
    t_s: float = math.nan  # when the velocity differenced last was received
    v_ne_mps: tuple[float, float] = (0.0, 0.0)
    a_ne_mps2: tuple[float, float] = (0.0, 0.0)

    def update(
        self, v_ne_mps: tuple[float, float], now_s: float, stale_after_s: float
    ) -> tuple[float, float]:
        """Take a report's velocity, received at ``now_s``; returns the acceleration estimate."""
        v = (float(v_ne_mps[0]), float(v_ne_mps[1]))
        if not all(math.isfinite(x) for x in v):
            return self.a_ne_mps2
        dt = now_s - self.t_s
        if not dt <= stale_after_s:  # the first report, or after a gap (NaN compares False)
            self.t_s, self.v_ne_mps, self.a_ne_mps2 = now_s, v, (0.0, 0.0)
        elif dt > 0.0:
            k = -math.expm1(-dt / self.time_constant_s)
            a_n, a_e = self.a_ne_mps2
            a_n += k * ((v[0] - self.v_ne_mps[0]) / dt - a_n)
            a_e += k * ((v[1] - self.v_ne_mps[1]) / dt - a_e)
            self.t_s, self.v_ne_mps, self.a_ne_mps2 = now_s, v, (a_n, a_e)
        return self.a_ne_mps2


@dataclass(slots=True)
class _Task:
    """This agent's memory of the running task."""

    seq: int = 0  # the swarm item being flown
    dwell_s: float = 0.0  # Boids/RPSO: time the centre has spent inside the current item
    finished: bool = False
    v_prev_ne_mps: tuple[float, float] = (0.0, 0.0)
    rpso_memory: object | None = None
    leader: int = 0
    leader_since_s: float = -math.inf  # when the present leader took over (this host's clock)
    leg_start_ne_m: tuple[float, float] | None = None  # Boids/RPSO: where the current leg began
    leg_before_ne_m: tuple[float, float] | None = None  # Boids/RPSO: where the leg before began
    course: CourseFilter | None = None  # formation: the way the formation faces
    course_of: int = 0  # the leader whose course it filters
    down_m: float = math.nan  # target task: the height this member keeps


class SwarmAgent:
    """One airship's share of the swarm."""

    def __init__(self, sysid: int, config: AgentConfig, seed: int | Sequence[int] | None = None):
        """``seed`` seeds the random numbers RPSO draws (``numpy.random.default_rng(seed)``; the
        sysid when None): the batch host and a live autopilot pass the same, so they draw the same."""
        if not 1 <= sysid <= MAX_SYSID:
            raise ValueError(f"sysid must be in 1..{MAX_SYSID}, got {sysid}")
        self.sysid = sysid
        self.config = config
        self._seed = sysid if seed is None else seed
        self.stats = AgentStats()
        self.mission: SwarmMission | None = None
        self._alive: set[int] = set()
        self._heard: dict[int, _Heard] = {}
        self._incoming: SwarmMission | None = None
        self._target: tuple[SwarmGoal, float] | None = None  # latest report, time received
        self._target_track = TargetTrack()
        self._engaged = False
        self._left = False
        self._task = _Task()
        self._seen_items: object = None  # the autopilot's mission object last seen
        self._commanded: FlightMode | None = None  # the mode this agent last set
        self._last_mode: FlightMode | None = None
        self._last_publish_s = -math.inf
        self._texts: list[str] = []
        self._warnings: list[str] = []
        self._role = Role.IDLE
        self._sim_t_s = math.nan  # this airship's own sim time (its latest measurement)
        self._last_step_s = math.nan  # when the last step ran (the host's clock)
        self._catch_up_until_s = -math.inf  # gained members: progress is the swarm's highest
        self._ghosts: dict[int, MemberState] = {}  # lost members, as last heard (separation)
        self._separating = False  # the separation layer flies (the controller's choice waits)
        self._way_round = WayRound()  # its way round a neighbour that blocks the way, if any
        self._separation_down_m = math.nan  # the height held while it does
        self._clear_since_s = -math.inf  # when the barrier last had to act (sim time)
        self._wanted: tuple[FlightMode, object] | None = None  # the controller's choice meanwhile
        self._asked_velocity: VelocitySetpoint | None = None  # this step's VELOCITY setpoint
        self._asked_setpoint: object | None = None  # this step's setpoint of any mode

    # --- what arrives from the mesh --------------------------------------------------------------
    def member_alive(self, sysid: int) -> None:
        if sysid != self.sysid and 1 <= sysid <= MAX_SYSID:
            if sysid not in self._alive and self._engaged:
                self._texts.append(f"swarm: airship {sysid} joined")
                self._catch_up_until_s = math.inf  # from the next step for SWM_STALE
            self._alive.add(sysid)

    def member_lost(self, sysid: int) -> None:
        if sysid in self._alive:
            self._alive.discard(sysid)
            heard = self._heard.pop(sysid, None)
            if heard is not None:
                self._ghosts[sysid] = heard.state  # it is still out there: keep clear of it
            self.stats.losses += 1
            self._texts.append(f"swarm: lost airship {sysid}")

    @property
    def members(self) -> frozenset[int]:
        """The other members whose liveliness this agent holds."""
        return frozenset(self._alive)

    def advance_clock(self, sim_t_s: float) -> None:
        """This airship's own sim time, which states are judged against (`step` sets it from the
        measurement; a host may set it before delivering a frame's states). A member's history that
        lies ahead of it (its clock went back: a restarted world) begins again."""
        self._sim_t_s = sim_t_s
        horizon = sim_t_s + FUTURE_TOLERANCE_S
        for sysid in [k for k, h in self._heard.items() if h.state.t_s > horizon]:
            del self._heard[sysid]

    def receive_state(self, state: MemberState, now_s: float) -> bool:
        """Take a member's state; False (and counted) when it is dropped."""
        if state.sysid == self.sysid:
            self.stats.dropped_own += 1
            return False
        if state.sysid not in self._alive:
            self.stats.dropped_foreign += 1
            return False
        if state.t_s > self._sim_t_s + FUTURE_TOLERANCE_S:  # never true before the clock is known
            self.stats.dropped_future += 1
            return False
        heard = self._heard.get(state.sysid)
        if heard is None:
            self._heard[state.sysid] = _Heard(state, now_s)
            self._ghosts.pop(state.sysid, None)
            self.stats.states += 1
            return True
        last, before = heard.state, heard.before
        if state.t_s >= last.t_s:
            ref = last
        elif before is not None and state.t_s >= before.t_s:
            ref = before  # the last was a stray that passed the checks: go on from the one before
        else:
            self.stats.dropped_stale += 1
            return False
        if not _plausible(ref, state):
            if before is None and ref is last:
                # one state heard so far is no history to hold the next to: the first may have
                # been the stray (a forger speaking first for a member that just joined)
                self._heard[state.sysid] = _Heard(state, now_s)
                self.stats.unconfirmed_replaced += 1
                return True
            self.stats.dropped_implausible += 1
            return False
        heard.state, heard.received_s, heard.before = state, now_s, ref  # no new record per state
        self._ghosts.pop(state.sysid, None)
        self.stats.states += 1
        return True

    def receive_target(
        self, target: SwarmGoal, now_s: float, report_t_s: float | None = None
    ) -> None:
        """The ground target's latest position and velocity (for the TARGET task); its
        acceleration is estimated from the velocities reported (`TargetTrack`), over the reports'
        own times (``report_t_s``, the world's sim time; the time received when not given: live,
        ``now_s`` is the wall clock, which a speed-up would make too short a time between them)."""
        t_s = now_s if report_t_s is None else report_t_s
        if report_t_s is not None and report_t_s > self._sim_t_s + FUTURE_TOLERANCE_S:
            self.stats.dropped_future_targets += 1  # it would stop the estimate for good
            return
        a_n, a_e = self._target_track.update(
            (target.v_north_mps, target.v_east_mps), t_s, self.config.stale_after_s
        )
        self._target = (replace(target, a_north_mps2=a_n, a_east_mps2=a_e), now_s)

    def target(self, now_s: float) -> SwarmGoal | None:
        """The target as last reported, if reported within the staleness timeout."""
        if self._target is None or now_s - self._target[1] > self.config.stale_after_s:
            return None
        return self._target[0]

    def receive_mission(self, mission: SwarmMission) -> bool:
        newest = self._incoming if self._incoming is not None else self.mission
        if not mission.supersedes(newest):
            self.stats.dropped_missions += 1
            return False
        self._incoming = mission
        self.stats.missions += 1
        return True

    # --- views -------------------------------------------------------------------------------------
    def others(self, now_s: float) -> list[MemberState]:
        """The live members' latest states (fresh within the staleness timeout), by system id."""
        stale = self.config.stale_after_s
        out = []
        for sysid in sorted(self._alive):
            heard = self._heard.get(sysid)
            if heard is not None and now_s - heard.received_s <= stale:
                out.append(heard.state)
        return out

    @property
    def role(self) -> Role:
        return self._role

    # --- the step ----------------------------------------------------------------------------------
    def step(self, autopilot: Autopilot, m: Measurement, now_s: float, dt_s: float) -> AgentOutput:
        """Read what changed on the autopilot, apply what arrived, and set this step's setpoint."""
        self.advance_clock(m.t_s)
        if now_s - self._last_step_s > self.config.stale_after_s:
            self._catch_up_until_s = math.inf  # this airship was frozen: the others went on
        if self._catch_up_until_s == math.inf:
            self._catch_up_until_s = now_s + self.config.stale_after_s
        self._last_step_s = now_s
        publish = self._local_changes(autopilot)
        changed = self._apply_incoming(autopilot)
        heard = self.others(now_s)
        others = [s for s in heard if s.mission_seq != LEFT]
        error = frame = math.nan
        leader = 0
        own = self._own_state(m, IDLE)
        self._asked_velocity = self._asked_setpoint = None
        if self._engaged and self.mission is not None and self.mission.active:
            if self.config.controller is SwarmController.FORMATION:
                error, leader, frame = self._formation(autopilot, m, others, now_s, dt_s)
            else:
                error = self._flock(autopilot, m, own, others, now_s, dt_s)
            self._separate(autopilot, m, heard)
        else:
            self._role = Role.LEFT if self._left else Role.IDLE
            self._separating, self._wanted = False, None
            self._way_round.release()
        self._last_mode = autopilot.mode
        seq = LEFT if self._left else (self._task.seq if self._engaged else IDLE)
        if self._engaged and self._task.finished and self.mission is not None:
            seq = len(self.mission.items)
        if self.mission is not None and now_s - self._last_publish_s >= self.config.republish_s:
            publish = self.mission
        if publish is not None:
            self._last_publish_s = now_s
        texts, warnings = tuple(self._texts), tuple(self._warnings)
        self._texts.clear()
        self._warnings.clear()
        return AgentOutput(replace(own, mission_seq=seq, **self._best()), publish, changed, texts,
                           self._role, leader, error, frame, warnings)  # fmt: skip

    # --- the ground station's doings, read off the autopilot ---------------------------------------
    def _local_changes(self, ap: Autopilot) -> SwarmMission | None:
        publish = None
        if ap.mission is not self._seen_items:
            first_look = self._seen_items is None
            self._seen_items = ap.mission
            if first_look and not ap.mission:
                pass  # an autopilot that starts without a mission has uploaded nothing
            elif self.mission is None or ap.mission != self.mission.items:
                self.mission = self._next_mission(ap.mission, active=False)
                self._disengage()
                publish = self.mission
        mode = ap.mode
        if (
            mode is not self._last_mode
            and mode is not self._commanded
            and self._last_mode is not None
        ):
            finished_here = self._commanded is FlightMode.MISSION and ap.progress.finished
            if mode is FlightMode.MISSION and ap.mission:
                self.mission = self._next_mission(
                    ap.mission, active=True, start=ap.progress.current
                )
                self._engage(ap.progress.current)
                self._commanded = FlightMode.MISSION
                self._texts.append(f"swarm: mission started at item {ap.progress.current}")
                publish = self.mission
            elif mode is FlightMode.TARGET:
                self.mission = self._next_mission(ap.mission, True, task=SwarmTask.TARGET)
                self._engage(0)
                self._commanded = FlightMode.TARGET
                self._texts.append("swarm: target tracking started")
                publish = self.mission
            elif self._engaged and not finished_here:
                self._engaged = False
                self._left = True
                self._commanded = None
                self._texts.append(
                    f"swarm: airship {self.sysid} left the task ({mode.value} from the ground)"
                )
        return publish

    def _next_mission(self, items, active: bool, start: int = 0,
                      task: SwarmTask = SwarmTask.MISSION) -> SwarmMission:  # fmt: skip
        """A mission made here, with the version after the newest seen (wrapping past 2^64-1)."""
        newest = self.mission
        if self._incoming is not None and self._incoming.supersedes(newest):
            newest = self._incoming
        version = 1 if newest is None else (newest.version + 1) % VERSION_MODULUS
        return SwarmMission(version, self.sysid, tuple(items), active, start, task)

    def _apply_incoming(self, ap: Autopilot) -> bool:
        incoming, self._incoming = self._incoming, None
        if incoming is None or not incoming.supersedes(self.mission):
            return False
        same_items = (
            self.mission is not None
            and incoming.items == self.mission.items
            and incoming.task is self.mission.task
        )
        mine = self.mission
        if mine is not None and mine.origin_sysid == self.sysid and incoming.origin_sysid != self.sysid \
                and not _same_items(incoming.items, mine.items):  # fmt: skip
            # within STATUSTEXT's 50 characters (up to airship 255 and 99 items)
            self._warnings.append(
                f"swarm: upload superseded by airship {incoming.origin_sysid} "
                f"({len(incoming.items)} items)"
            )
        self.mission = incoming
        changed = False
        if not same_items or ap.mission != incoming.items:
            ap.set_mission(incoming.items)
            self._seen_items = ap.mission
            changed = True
        if incoming.active and not (self._engaged and same_items):
            self._engage(incoming.start_seq)
            what = "target tracking" if incoming.task is SwarmTask.TARGET else "task"
            self._texts.append(f"swarm: {what} started by airship {incoming.origin_sysid}")
        elif not incoming.active and self._engaged:
            self._disengage()
            ap.set_mode(FlightMode.HOLD)
            self._commanded = FlightMode.HOLD
        return changed

    def _engage(self, seq: int) -> None:
        self._engaged, self._left = True, False
        self._task = _Task(seq=seq)

    def _disengage(self) -> None:
        self._engaged = False
        self._task = _Task()

    # --- formation ---------------------------------------------------------------------------------
    def _formation(self, ap: Autopilot, m: Measurement, others, now_s: float, dt_s: float):
        """(error, leader, frame) of this step in the formation."""
        items = self.mission.items
        tracking = self.mission.task is SwarmTask.TARGET
        states = {s.sysid: s for s in others}
        # the item the swarm is at: the highest any member flying the task published
        seen = [s.mission_seq for s in others if s.mission_seq >= 0]
        members = sorted([self.sysid, *states])
        leader = members[0]
        catching_up = now_s <= self._catch_up_until_s
        if leader != self._task.leader:
            if self._task.leader != 0:
                self.stats.leader_changes += 1
                who = "this airship" if leader == self.sysid else f"airship {leader}"
                self._texts.append(f"swarm: {who} leads from item {self._task.seq}")
                self._task.leader_since_s = now_s
            self._task.leader = leader
        if leader == self.sysid:
            self._role = Role.LEADER
            if tracking:
                return self._lead_target(ap, m, now_s), leader, math.nan
            if catching_up and seen and max(seen) > self._task.seq and not self._task.finished:
                # back among members that went on without it: it leads on from their item
                self._task.seq = max(seen)
                self._texts.append(f"swarm: leading on from the swarm's item {max(seen)}")
                if self._task.seq >= len(items):
                    self._finish(ap, items)
                else:
                    ap.set_current_item(self._task.seq)
            if ap.progress.finished and not self._task.finished:
                # the autopilot flew the last item (and holds there): the swarm's task is done
                self._task.finished = True
                self._texts.append("swarm: mission finished")
                self._commanded = ap.mode
            if (
                ap.mode is not FlightMode.MISSION
                and not self._task.finished
                and not self._separating
            ):  # the layer hands MISSION back, at this item
                seq = min(self._task.seq, len(items) - 1)
                ap.set_current_item(seq)
                self._set_mode(ap, FlightMode.MISSION)
            if ap.mode is FlightMode.MISSION or ap.progress.finished:
                self._task.seq = ap.progress.current
            return math.nan, leader, math.nan
        self._role = Role.FOLLOWER
        leader_state = states[leader]
        if tracking:
            pass  # no items to mirror: the leader's progress is the target
        elif leader_state.mission_seq >= 0:
            seq = leader_state.mission_seq
            if now_s - self._task.leader_since_s <= self.config.stale_after_s:
                seq = max(seq, self._task.seq)  # a new leader is no reason to go back an item
            self._follow_progress(ap, seq, items)
        elif seen:
            self._task.seq = max(self._task.seq, max(seen))
        slot = formation_slots(self.config.shape, members, self.config.spacing_m)[self.sysid]
        frame = self._formation_frame(leader_state, items, tracking, now_s, dt_s, len(members))
        ahead = states.get(slot.leader_sysid)
        if ahead is None:
            return math.nan, leader, frame
        down = self._item_down(items, m) if not tracking else self._task_down(m)
        down -= members.index(self.sysid) * self.config.altitude_step_m
        ahead_ne = _extrapolated_ne(ahead, m.t_s)
        sp = FollowSetpoint(ahead_ne[0], ahead_ne[1], ahead.yaw_rad, ahead.v_ned_mps[0],
                            ahead.v_ned_mps[1], slot.rho_d_m, slot.zeta_d_rad, down, frame)  # fmt: skip
        self._fly(ap, FlightMode.FOLLOW, sp)
        slot_ne = slot_position(ahead_ne, frame, slot.rho_d_m, slot.zeta_d_rad)
        return math.hypot(slot_ne[0] - m.p_ned_m[0], slot_ne[1] - m.p_ned_m[1]), leader, frame

    def _formation_frame(self, leader: MemberState, items, tracking: bool, now_s: float,
                         dt_s: float, member_count: int) -> float:  # fmt: skip
        """The way the formation faces: the formation leader's course, filtered (a new leader
        starts a new filter: facing the way its nose points, or, if it is slow, from it to where
        it goes, `_leader_goal_ne`, if that is known), modulo the layout's symmetry."""
        task = self._task
        if task.course is None or task.course_of != leader.sysid:
            start, goal_ne = math.nan, self._leader_goal_ne(items, tracking, now_s)
            if goal_ne is not None:
                d_n, d_e = goal_ne[0] - leader.ne_m[0], goal_ne[1] - leader.ne_m[1]
                start = math.atan2(d_e, d_n) if math.hypot(d_n, d_e) > 1.0 else math.nan
            task.course, task.course_of = CourseFilter(start_rad=start), leader.sysid
        symmetry = frame_symmetry_rad(self.config.shape, member_count)
        return task.course.update(leader.v_ne_mps, leader.yaw_rad, dt_s, symmetry)

    def _leader_goal_ne(self, items, tracking: bool, now_s: float):
        """Where the formation leader is going: the target, or the swarm's present item with a
        position (`_next_positional`); None if neither is known."""
        if tracking:
            target = self.target(now_s)
            return None if target is None else (target.north_m, target.east_m)
        seq = _next_positional(items, max(self._task.seq, 0))
        return (items[seq].north_m, items[seq].east_m) if seq < len(items) else None

    def _task_down(self, m: Measurement) -> float:
        """The height a target-tracking follower keeps: the one it had when the task began."""
        if math.isnan(self._task.down_m):
            self._task.down_m = m.p_ned_m[2]
        return self._task.down_m

    def _lead_target(self, ap: Autopilot, m: Measurement, now_s: float) -> float:
        """The leader tracks the target walk-stop-walk; holds where it is while none is reported."""
        target = self.target(now_s)
        if target is None:
            if ap.mode is not FlightMode.HOLD:
                self._set_mode(ap, FlightMode.HOLD)
            return math.nan
        sp = TargetSetpoint(target.north_m, target.east_m, target.v_north_mps, target.v_east_mps)
        self._fly(ap, FlightMode.TARGET, sp)
        return math.hypot(target.north_m - m.p_ned_m[0], target.east_m - m.p_ned_m[1])

    def _follow_progress(self, ap: Autopilot, seq: int, items) -> None:
        """Mirror the leader's item on this airship's mission progress (its MISSION_CURRENT)."""
        if seq >= len(items):
            if not self._task.finished:
                self._finish(ap, items)
            self._task.seq = len(items)
            return
        self._task.seq = seq
        self._mirror_progress(ap, seq)

    def _item_down(self, items, m: Measurement) -> float:
        for item in items[min(self._task.seq, len(items) - 1) :: -1]:
            if not math.isnan(item.down_m):
                return item.down_m
        return m.p_ned_m[2]

    # --- Boids and RPSO ----------------------------------------------------------------------------
    def _flock(self, ap: Autopilot, m: Measurement, own: MemberState, others, now_s: float,
               dt_s: float) -> float:  # fmt: skip
        """Set the flock's velocity; returns the swarm centre's distance to the route (the leg
        flown and the one before, `path_distance_m`) or to the target."""
        self._role = Role.MEMBER
        if self.mission.task is SwarmTask.TARGET:
            return self._flock_target(ap, m, own, others, now_s, dt_s)
        items = self.mission.items
        seen = [s.mission_seq for s in others if s.mission_seq >= 0]
        task = self._task
        if seen and max(seen) > task.seq:
            task.seq, task.dwell_s = max(seen), 0.0
            # the leg now flown starts at the last item with a position before it
            for prev in items[min(task.seq, len(items)) - 1 :: -1]:
                if not math.isnan(prev.north_m):
                    task.leg_before_ne_m = task.leg_start_ne_m
                    task.leg_start_ne_m = (prev.north_m, prev.east_m)
                    break
        task.seq = _next_positional(items, task.seq)
        if task.seq >= len(items):
            if not task.finished:
                self._finish(ap, items)
                self._set_mode(ap, FlightMode.HOLD)
            return math.nan
        item = items[task.seq]
        radius = item.reached_radius_m
        goal = SwarmGoal(
            item.north_m, item.east_m, down_m=self._item_down(items, m), radius_m=radius
        )
        centre = np.mean([own.ne_m, *(s.ne_m for s in others)], axis=0)
        if task.leg_start_ne_m is None:
            task.leg_start_ne_m = (float(centre[0]), float(centre[1]))
        route = [task.leg_start_ne_m, goal.ne_m]
        if task.leg_before_ne_m is not None:
            route.insert(0, task.leg_before_ne_m)
        error = path_distance_m((float(centre[0]), float(centre[1])), route)
        if math.hypot(centre[0] - goal.north_m, centre[1] - goal.east_m) <= radius:
            task.dwell_s += dt_s
            if task.dwell_s >= item.dwell_s:
                task.seq, task.dwell_s = _next_positional(items, task.seq + 1), 0.0
                task.leg_before_ne_m, task.leg_start_ne_m = task.leg_start_ne_m, goal.ne_m
        if task.seq < len(items):
            self._mirror_progress(ap, task.seq)
        # the laws fly toward a point on the leg ahead of the centre (swarm/boids.py, leg_goal)

        ahead_m = (self.config.boids.goal_range_m if self.config.controller is SwarmController.BOIDS
                   else self.config.rpso.leg_lookahead_m)  # fmt: skip
        v = self._velocity(own, others, leg_goal(goal, task.leg_start_ne_m, centre, ahead_m), dt_s)
        task.v_prev_ne_mps = v
        sp = VelocitySetpoint(v[0], v[1], goal.down_m)
        self._fly(ap, FlightMode.VELOCITY, sp)
        return error

    def _flock_target(self, ap: Autopilot, m: Measurement, own: MemberState, others,
                      now_s: float, dt_s: float) -> float:  # fmt: skip
        target = self.target(now_s)
        if target is None:
            if ap.mode is not FlightMode.HOLD:
                self._set_mode(ap, FlightMode.HOLD)
            return math.nan
        goal = replace(target, down_m=m.p_ned_m[2], radius_m=TARGET_LIMIT_DISTANCE_M)
        centre = np.mean([own.ne_m, *(s.ne_m for s in others)], axis=0)
        v = self._velocity(own, others, goal, dt_s)
        self._task.v_prev_ne_mps = v
        self._fly(ap, FlightMode.VELOCITY, VelocitySetpoint(v[0], v[1], goal.down_m))
        return math.hypot(centre[0] - goal.north_m, centre[1] - goal.east_m)

    @functools.cached_property
    def rng(self) -> np.random.Generator:
        """RPSO's random numbers, made on first use: only RPSO draws any, and ``numpy.random`` is
        3.2 MiB of resident memory an autopilot flying formation or Boids never needs (measured
        here: ``import numpy.random`` after ``import numpy``)."""
        return np.random.default_rng(self._seed)

    def _velocity(self, own, others, goal, dt_s) -> tuple[float, float]:
        task = self._task
        if self.config.controller is SwarmController.BOIDS:
            return boids_agent_velocity(
                own, others, goal, task.v_prev_ne_mps, self.config.boids, dt_s
            )
        if task.rpso_memory is None:
            task.rpso_memory = RpsoMemory()  # no personal best yet: the first step takes here
        v, task.rpso_memory = rpso_agent_step(own, others, goal, task.rpso_memory, task.v_prev_ne_mps,
                                              self.config.rpso, self.rng)  # fmt: skip
        return v

    def _best(self) -> dict[str, float]:
        mem = self._task.rpso_memory
        if mem is None:
            return {}
        return {"best_north_m": mem.best_ne_m[0], "best_east_m": mem.best_ne_m[1],
                "best_fitness": mem.best_fitness}  # fmt: skip

    # --- separation ------------------------------------------------------------------------------
    def _separate(self, ap: Autopilot, m: Measurement, heard: list[MemberState]) -> None:
        """The separation layer (swarm/separation.py): fly the barrier's velocity while the one
        the controller asks for (or, in a mode of the autopilot's own guidance, the one it flies)
        would close on a neighbour or a ghost too fast; hand back when it would not."""
        ranked = self.config.controller is SwarmController.FORMATION
        neighbours = [Neighbour((*_extrapolated_ne(s, m.t_s), s.p_ned_m[2]), s.v_ne_mps,
                                share=(1.0 if s.sysid < self.sysid else 0.0) if ranked else 0.5,
                                v_down_mps=s.v_ned_mps[2])
                      for s in heard]  # fmt: skip
        wind_ne = (m.wind_ned_mps[0], m.wind_ned_mps[1])
        brake = KINEMATIC_PARAMS.a_brake_mps2 if ap.inner_loop is InnerLoop.KINEMATIC else None
        for ghost in self._ghosts.values():
            neighbours += ghost_neighbours(ghost.p_ned_m, ghost.v_ne_mps, wind_ne,
                                           m.t_s - ghost.t_s, SEPARATION_PARAMS, brake)  # fmt: skip
        asked = self._asked_velocity
        if asked is not None:
            wanted_v = (asked.v_north_mps, asked.v_east_mps)
        elif self._separating:  # what the controller is after, to know when to hand back
            wanted_v = self._intent_velocity(m)
        else:  # what the autopilot's own guidance flies
            wanted_v = (m.v_ned_mps[0], m.v_ned_mps[1])
        way = self._way_velocity(ap, m)
        if way is None:
            self._way_round.release()
        way_round, toward, goal_v = (None, None, None) if way is None else (self._way_round, *way)
        v, acting = separation_velocity(m.p_ned_m, wanted_v, neighbours, SEPARATION_PARAMS,
                                        m.v_ned_mps, m.yaw_rad, ap.wind_estimate_ne_mps,
                                        way_round, toward, goal_v, m.t_s)  # fmt: skip
        if not acting and self._separating and m.t_s - self._clear_since_s < HANDBACK_S:
            acting = True  # clear, but not for long enough yet: keep flying it (no chatter)
        elif acting:
            self._clear_since_s = m.t_s
        if acting:
            if not self._separating:
                self._separating = True
                self._separation_down_m = m.p_ned_m[2]
                if ap.mode is not FlightMode.VELOCITY:
                    # what to go back to; a mode with a setpoint (FOLLOW, TARGET) is asked for
                    # again at every step, and the latest ask replaces this
                    self._wanted = (ap.mode, None)
            down = asked.down_m if asked is not None else self._separation_down_m
            # The barrier's velocity faces the wind only below SEPARATION_NOSE_WIND_MPS of air
            # speed, a formation member's not at all (the module's constant says why)
            below = 0.0 if ranked else SEPARATION_NOSE_WIND_MPS
            sp = VelocitySetpoint(v[0], v[1], down, nose_wind_below_mps=below)
            self.stats.separation_steps += 1
            if ap.mode is FlightMode.VELOCITY:
                ap.update_setpoint(sp)
            elif ap.set_mode(FlightMode.VELOCITY, sp):
                self._commanded = FlightMode.VELOCITY
            return
        if self._separating:
            self._separating = False
            wanted, self._wanted = self._wanted, None
            if wanted is not None:
                self._fly(ap, *wanted)

    def _intent_velocity(self, m: Measurement) -> tuple[float, float]:
        """While the separation layer flies: the ground velocity the controller's own mode is
        after, to know when to hand back: a follower's slot's velocity and the way to it, a
        leader's target's, else the airship's own velocity. Not the velocity flown while the layer
        acts: fed its own output back, the layer would hold an airship on whatever course the
        barrier left it (two followers drifted off downwind, 18 m apart, for good)."""
        sp = self._controller_setpoint()
        if isinstance(sp, FollowSetpoint):
            frame = sp.frame_rad if math.isfinite(sp.frame_rad) else sp.leader_yaw_rad
            slot = slot_position((sp.leader_north_m, sp.leader_east_m), frame, sp.rho_d_m,
                                 sp.zeta_d_rad)  # fmt: skip
            return _toward(slot, m.p_ned_m, (sp.leader_v_north_mps, sp.leader_v_east_mps))
        if isinstance(sp, TargetSetpoint):
            return _toward((sp.north_m, sp.east_m), m.p_ned_m, (sp.v_north_mps, sp.v_east_mps))
        return (m.v_ned_mps[0], m.v_ned_mps[1])

    def _way_velocity(
        self, ap: Autopilot, m: Measurement
    ) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The way to where the controller wants the airship, as a velocity, and how fast that
        place moves: what the separation layer goes round a ghost for when it blocks the way
        (swarm/separation.py, "A way round"). A formation leader's: the way to its target and
        the target's velocity (as ``_intent_velocity``), or, flying the mission, the way to its
        item at the cruise speed. Only the way round is judged by it, not when to hand back.
        None for a follower, whose slot moves with its leader (given a way to its slot, follower
        4 of tests/integration/test_swarm_partition.py ended 31-33 m off it in two runs of
        three, against 1-2 m), and for the flocks (Boids, RPSO), which ask for velocities, not
        places: a member pressing into its packed flock is no member blocked on its way."""
        still = (0.0, 0.0)
        if self.config.controller is not SwarmController.FORMATION:
            return None
        sp = self._controller_setpoint()
        if isinstance(sp, FollowSetpoint):
            return None  # a follower's slot moves with its leader, who goes round for it
        if isinstance(sp, TargetSetpoint):
            return self._intent_velocity(m), (sp.v_north_mps, sp.v_east_mps)
        if sp is None and self._role is Role.LEADER and ap.mission:
            seq = _next_positional(ap.mission, self._task.seq)
            if seq < len(ap.mission) and not self._task.finished:
                item = ap.mission[seq]
                way = _toward((item.north_m, item.east_m), m.p_ned_m, still,
                              ap.progress.cruise_speed_mps)  # fmt: skip
                return way, still
        return None

    def _controller_setpoint(self):
        """The setpoint the controller's own mode is after: the one waiting while the separation
        layer flies, else this step's."""
        wanted = self._wanted[1] if self._wanted is not None else None
        return wanted if wanted is not None else self._asked_setpoint

    # --- helpers -----------------------------------------------------------------------------------
    def _set_mode(self, ap: Autopilot, mode: FlightMode, setpoint=None) -> None:
        if self._separating:  # the separation layer flies: this is what to fly after it
            self._wanted = (mode, setpoint)
            return
        if ap.set_mode(mode, setpoint):
            self._commanded = mode

    def _fly(self, ap: Autopilot, mode: FlightMode, setpoint) -> None:
        """This step's setpoint: a new one for the mode being flown, or enter the mode with it."""
        self._asked_setpoint = setpoint
        if mode is FlightMode.VELOCITY:
            self._asked_velocity = setpoint
        if self._separating:
            self._wanted = (mode, setpoint)
        elif ap.mode is mode:
            ap.update_setpoint(setpoint)
        else:
            self._set_mode(ap, mode, setpoint)

    def _finish(self, ap: Autopilot, items) -> None:
        """The swarm's mission is done: this airship's progress says so (MISSION_CURRENT complete)."""
        self._task.finished = True
        self._texts.append("swarm: mission finished")
        ap.progress = replace(ap.progress, current=len(items), finished=True)

    def _mirror_progress(self, ap: Autopilot, seq: int) -> None:
        """Show the swarm's item as this airship's current item, flown by another law."""
        if ap.progress.current != seq:
            ap.progress = replace(ap.progress, current=seq, finished=False)

    def _own_state(self, m: Measurement, seq: int) -> MemberState:
        return MemberState(self.sysid, m.t_s, m.p_ned_m, m.v_ned_mps, m.yaw_rad, seq)


def _same_items(a: Sequence[MissionItem], b: Sequence[MissionItem]) -> bool:
    """Item for item equal, a NaN field (no speed, no position) equal to a NaN."""

    def key(item: MissionItem) -> tuple:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in astuple(item))

    return len(a) == len(b) and all(key(x) == key(y) for x, y in zip(a, b, strict=True))


def _plausible(last: MemberState, state: MemberState) -> bool:
    """Whether a member could have flown from its ``last`` state to ``state`` in the time between."""
    dt = max(state.t_s - last.t_s, 0.0)
    moved = math.dist(last.p_ned_m, state.p_ned_m)
    return moved <= PLAUSIBLE_SPEED_MPS * dt + PLAUSIBLE_SLACK_M


# The separation layer hands back to the controller once the controller's own choice has met the
# barrier for this long: handing back at the first clear step, a follower in turbulence switched
# between FOLLOW and VELOCITY every 0.1 s.
HANDBACK_S = 2.0
INTENT_GAIN_PER_S = 0.1  # the way to a slot or a target, as a velocity: 1/s of the distance
INTENT_MAX_MPS = 15.0  # NOAMAY's top airspeed


def _toward(goal_ne, p_ned, v_goal_ne, max_mps: float = INTENT_MAX_MPS) -> tuple[float, float]:
    """The goal's velocity plus INTENT_GAIN_PER_S of the way to it, at most ``max_mps``."""
    vn = v_goal_ne[0] + INTENT_GAIN_PER_S * (goal_ne[0] - p_ned[0])
    ve = v_goal_ne[1] + INTENT_GAIN_PER_S * (goal_ne[1] - p_ned[1])
    scale = min(1.0, max_mps / max(math.hypot(vn, ve), 1e-9))
    return (vn * scale, ve * scale)


def _extrapolated_ne(s: MemberState, t_s: float) -> tuple[float, float]:
    """Where a member is at sim time ``t_s``, from its last state (at most a second ahead)."""
    lag = min(max(t_s - s.t_s, 0.0), 1.0)
    return (s.p_ned_m[0] + s.v_ned_mps[0] * lag, s.p_ned_m[1] + s.v_ned_mps[1] * lag)


def _next_positional(items: Sequence[MissionItem], seq: int) -> int:
    """The first item at or after ``seq`` with a position to fly to (len(items) if none)."""
    flyable = {MissionCommand.WAYPOINT, *HOVER_COMMANDS}
    while seq < len(items) and not (
        items[seq].command in flyable and not math.isnan(items[seq].north_m)
    ):
        seq += 1
    return seq


__all__ = [
    "IDLE",
    "LEFT",
    "AgentConfig",
    "AgentOutput",
    "AgentStats",
    "Role",
    "SwarmAgent",
    "SwarmController",
    "SwarmMission",
    "SwarmTask",
    "TargetTrack",
]

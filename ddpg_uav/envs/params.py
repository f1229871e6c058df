"""Typed task constants of the envs; they double as Hydra structured-config schemas.

Only plain scalars and enums (Hydra/OmegaConf schemas), every field has a default, and ``__post_init__``
validates and raises ``ValueError("<field> must be <range>, got <value>")``, so a bad value fails at env
construction, not in the middle of a run. The env keeps the object it was given as ``env.unwrapped.params``
and derives its constants from it once: treat it as read-only after the env is built.

Where the paper fixes a value (section 4: arena 50 km x 50 km x 5 km, T = 500 decisions, decision cycle 0.1 s,
3 deg heading tolerance of section 4.2) the default is the paper's; every other default is a stated choice,
with its reason beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from numbers import Integral, Real
from typing import Any, Optional, Union

from ddpg_uav.sim.turbulence import Turbulence, intensity

__all__ = [
    "TurnModel",
    "RewardForm",
    "Turbulence",
    "FlightParams",
    "PositionParams",
    "AttitudeParams",
    "EndpointParams",
    "EndpointPotential",
    "Position3DParams",
    "Endpoint3DParams",
    "TargetMotion",
    "InterceptParams",
    "TailEntryParams",
]


class TurnModel(str, Enum):
    """How the action N_a becomes the controls of eq. (3) (see ``ddpg_uav.sim.dynamics.controls_from_action``)."""

    COORDINATED = "coordinated"
    """Coordinated level turn: N_y = sqrt(1 + N_a^2), gamma_c = atan(N_a); theta = 0, v constant (default)."""
    PAPER = "paper"
    """Eq. (5) as printed: N_y = |N_a|, gamma_c in {0, pi}; the aircraft pitches and never turns."""
    # Lower-case aliases: OmegaConf parses enum overrides by member name (task.turn_model=paper).
    coordinated = "coordinated"
    paper = "paper"


class EndpointPotential(str, Enum):
    """The endpoint task's shaping potential Phi under ``reward=shaped`` (``ddpg_uav.envs.endpoint``)."""

    APPROACH_PATH = "approach_path"
    """Default. Phi = eq. (11) with D_T replaced by the length of a path that turns onto the line of sight at
    full rate, flies it, and turns onto psi_T at the target: D_T + R (abs(delta_psi_T) + abs(wrap(delta_psi_c -
    delta_psi_T))), R = v^2 / (g na_max); the second angle is eq. (13)'s, measured from the line of sight.
    Measured on 5 seeds (docs/endpoint.md): best.pt 84.6-99.7% of the test starts, three seeds >= 98.4%."""
    HEADING_FADE = "heading_fade"
    """Phi = eq. (11) + w_heading * max(0, 1 - D_T / heading_range) * eq. (13): the distance and overload terms
    everywhere, the heading error's term fading in near the ring (the default until 2026-12-17: 87.7-96.7%)."""
    approach_path = "approach_path"  # lower-case aliases for OmegaConf, see TurnModel
    heading_fade = "heading_fade"


class RewardForm(str, Enum):
    """Which per-step reward the envs pay (PAPER-NOTES item 7)."""

    SHAPED = "shaped"
    """Default. r = shaping_gamma * Phi(s') - Phi(s) + eq. (14), Phi = eq. (11) or (13), Phi(terminal) = 0:
    potential-based shaping (Ng, Harada and Russell 1999), which keeps the optimal policy of the sparse
    +-1 problem, so entering the ring / tolerance is always worth more than loitering outside it."""
    PAPER = "paper"
    """As printed: eq. (11) or (13) every step, plus eq. (14) on the ending step. Every step pays a positive
    amount, so with gamma = 0.99 loitering just outside the goal is worth more than reaching it."""
    shaped = "shaped"  # lower-case aliases for OmegaConf, see TurnModel
    paper = "paper"


MAX_EPISODE_STEPS = 100_000
"""The most decisions an episode may have (``task.max_steps``)."""


def _fail(name: str, rule: str, value: Any) -> ValueError:
    return ValueError(f"{name} must be {rule}, got {value!r}")


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value) or value <= 0:
        raise _fail(name, "a finite number > 0", value)
    return float(value)


def _unit(name: str, value: Any, *, open_low: bool = False) -> float:
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value > 1 or value < 0 or (open_low and value == 0):
        raise _fail(name, "in (0, 1]" if open_low else "in [0, 1]", value)
    return float(value)


def _non_negative(name: str, value: Any) -> float:
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value) and float(value) >= 0
    if not ok:
        raise _fail(name, "a finite number >= 0", value)
    return float(value)


def _optional_finite(name: str, value: Any) -> float | None:
    if value is None:
        return None
    if not (isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)):
        raise _fail(name, "a finite number or null", value)
    return float(value)


def _open_half_turn(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not (0.0 < float(value) < math.pi):
        raise _fail(name, "in (0, pi) rad", value)
    return float(value)


def _count(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
        raise _fail(name, "an integer >= 1", value)
    return int(value)


def _enum(name: str, kind: type[Enum], value: Any) -> Any:
    try:
        return kind(value)
    except ValueError:
        raise _fail(name, f"one of {[m.value for m in kind]}", value) from None


@dataclass
class FlightParams:
    """Constants shared by both tasks: aircraft, decision cycle, arena, turn model and reward form."""

    speed: float = 200.0
    """Airspeed v [m/s] at the start (constant in the coordinated turn model). Not in the paper; a typical
    UAV cruise speed, with which the paper's 50 s episode covers 10 km."""
    na_max: float = 4.0
    """Largest lateral overload |N_a| (the paper's N_y^max) [g]: turn radius v^2/(g na_max) = 1019 m and turn
    rate 11.2 deg/s at 200 m/s. Not in the paper; a moderate UAV load limit."""
    dt: float = 0.1
    """Decision cycle [s] (paper section 4)."""
    max_steps: int = 500
    """Decisions per episode T (paper section 4); reaching it truncates the episode. At most
    :data:`MAX_EPISODE_STEPS` (100 000: 10 000 s of flight at dt = 0.1 s, 200 times the paper's T), so that a
    test of 1 000 episodes ends."""
    substeps: int = 1
    """RK4 sub-steps per decision. One is enough: RK4 with dt = 0.1 s on a max-rate level turn is off the
    closed-form circle by 1e-7 m after 50 s (measured by ``python -m ddpg_uav.bench.env``)."""
    g: float = 9.81
    """Gravitational acceleration [m/s^2]."""
    arena_x: float = 50_000.0
    """Arena extent north, x in [0, arena_x] [m] (paper section 4: 50 km)."""
    arena_z: float = 50_000.0
    """Arena extent east, z in [0, arena_z] [m] (paper section 4: 50 km)."""
    arena_height: float = 5_000.0
    """Arena height, y in [0, arena_height] [m] (paper section 4: 5 km). Aircraft start at mid-height."""
    turn_model: TurnModel = TurnModel.COORDINATED
    """Action mapping, see :class:`TurnModel`. Default coordinated: eq. (5) as printed cannot turn."""
    reward: RewardForm = RewardForm.SHAPED
    """Reward form, see :class:`RewardForm`. Default shaped: the printed one pays for not succeeding."""
    shaping_gamma: float = 0.99
    """gamma of the potential shaping; set it to the agent's discount (0.99) so the optimum is kept exactly."""
    wind_speed: float = 0.0
    """Steady horizontal wind [m/s], added to the ground velocity of eq. (3): the aircraft flies through an air
    mass that moves. 0 (the default) is still air, the paper's model, and draws nothing from the generator."""
    wind_speed_max: Optional[float] = None
    """With a value: each episode's wind speed is uniform in [wind_speed, wind_speed_max] (training a policy that
    holds up in wind). None: every episode has wind_speed."""
    wind_direction: Optional[float] = None
    """Where the wind blows from [deg, clockwise from north, as a weather report gives it]; None: uniform per
    episode. The observation stays the paper's: the agent does not see the wind."""
    turbulence: Turbulence = Turbulence.NONE
    """Dryden turbulence on top of the steady wind (:mod:`ddpg_uav.sim.turbulence`: MIL-F-8785C medium/high
    altitude, the intensity of the level at the start altitude arena_height / 2, 2500 m by default). ``none``
    (the default) draws nothing from the generator."""
    step_turn_obs: bool = False
    """False (the paper's eq. 6): the observation as printed. True: it also ends with each of its angles (the
    bearing delta_psi_T, the heading error delta_psi_c; the endpoint task has both) in units of one decision's
    full-rate turn w dt = g na_max dt / v, clipped to [-1, 1]. Eq. (6)'s angle / pi puts the whole last decision
    of a turn (w dt = 1.1 deg by default) into 0.6% of its range, so a network must grow a gain of ~160 to fly it
    without overshooting; this entry shows it at a gain of 1."""

    def __post_init__(self) -> None:
        self.speed = _positive("speed", self.speed)
        self.na_max = _positive("na_max", self.na_max)
        self.dt = _positive("dt", self.dt)
        self.max_steps = _count("max_steps", self.max_steps)
        if self.max_steps > MAX_EPISODE_STEPS:
            raise _fail("max_steps", f"<= {MAX_EPISODE_STEPS} (decisions per episode)", self.max_steps)
        self.substeps = _count("substeps", self.substeps)
        self.g = _positive("g", self.g)
        self.arena_x = _positive("arena_x", self.arena_x)
        self.arena_z = _positive("arena_z", self.arena_z)
        self.arena_height = _positive("arena_height", self.arena_height)
        self.turn_model = _enum("turn_model", TurnModel, self.turn_model)
        self.reward = _enum("reward", RewardForm, self.reward)
        self.shaping_gamma = _unit("shaping_gamma", self.shaping_gamma)
        self.wind_speed = _non_negative("wind_speed", self.wind_speed)
        airspeed = f"< speed ({self.speed} m/s: a wind at or above the airspeed blows the aircraft backwards)"
        if self.wind_speed >= self.speed:
            raise _fail("wind_speed", airspeed, self.wind_speed)
        if self.wind_speed_max is not None:
            self.wind_speed_max = _non_negative("wind_speed_max", self.wind_speed_max)
            if self.wind_speed_max < self.wind_speed:
                raise _fail("wind_speed_max", f">= wind_speed ({self.wind_speed}) or null", self.wind_speed_max)
            if self.wind_speed_max >= self.speed:
                raise _fail("wind_speed_max", f"{airspeed} or null", self.wind_speed_max)
        self.wind_direction = _optional_finite("wind_direction", self.wind_direction)
        self.turbulence = _enum("turbulence", Turbulence, self.turbulence)
        if not isinstance(self.step_turn_obs, bool):
            raise _fail("step_turn_obs", "true or false", self.step_turn_obs)
        if self.turbulence is not Turbulence.NONE:
            try:
                intensity(self.turbulence, self.flight_altitude)
            except ValueError as err:
                raise _fail(
                    "arena_height / 2", "above 2000 ft (609.6 m) for task.turbulence", self.flight_altitude
                ) from err

    @property
    def windy(self) -> bool:
        """Whether any episode can have wind (else the envs skip every wind draw and term)."""
        return self.wind_speed > 0 or (self.wind_speed_max is not None and self.wind_speed_max > 0)

    @property
    def flight_altitude(self) -> float:
        """Altitude every episode starts (and, in the coordinated turn model, stays) at: arena_height / 2 [m]."""
        return 0.5 * self.arena_height

    @property
    def turbulence_intensity(self) -> float:
        """rms Dryden gust sigma [m/s] of :attr:`turbulence` at :attr:`flight_altitude` (0 without turbulence)."""
        return intensity(self.turbulence, self.flight_altitude)

    @property
    def turn_radius(self) -> float:
        """Tightest level-turn radius v^2 / (g na_max) [m] (PAPER-NOTES item 2)."""
        return self.speed**2 / (self.g * self.na_max)

    @property
    def max_turn_rate(self) -> float:
        """Fastest level-turn rate g na_max / v [rad/s]."""
        return self.g * self.na_max / self.speed

    @property
    def step_turn(self) -> float:
        """Heading change of one decision at the fastest rate, w dt = g na_max dt / v [rad]."""
        return self.g * self.na_max * self.dt / self.speed

    @property
    def episode_distance(self) -> float:
        """Distance flown in one full episode, max_steps * dt * speed [m] (10 km by default)."""
        return self.max_steps * self.dt * self.speed


@dataclass
class PositionParams(FlightParams):
    """Position task (paper sections 2.3(2), 2.4(1), 4.1): fly into the ring D_T <= d_min around a fixed point.

    The target is the arena centre at mid-height; the start is ``start_distance`` from it, drawn uniformly in
    [start_distance_min, start_distance_max], at a uniform random bearing, with a uniform random heading.
    """

    d_min: float = 500.0
    """End-condition radius D_min of eq. (10) [m] ("the endpoint ring"). Not in the paper; about half the
    turn radius, so the ring is entered by a deliberate approach, not by a lucky pass."""
    d_max: float = 10_000.0
    """D_T^max of eq. (11) and the observation scale [m]: one episode's flight distance (500 x 0.1 s x 200 m/s),
    the farthest a target can be and still be reached in time. (D_max - D_T)/D_max is in [0.4, 0.8] at the
    start and is not clipped; it goes negative only if the aircraft flies away for most of the episode."""
    w_distance: float = 0.5
    """omega_D of eq. (11), in [0, 1]. Not in the paper; equal weights."""
    w_overload: float = 0.5
    """omega_N of eq. (11), in [0, 1]. Not in the paper; equal weights."""
    start_distance_min: float = 2_000.0
    """Closest start [m]; > d_min so no episode starts in the ring (about two turn radii)."""
    start_distance_max: float = 6_000.0
    """Farthest start [m]. Not 8 km: pointing straight away at 8 km, the turn-around (~3.5 km of arc) plus the
    run back needs ~55 s > the 50 s episode; at 6 km the worst case takes 45 s, leaving 10% slack
    (PAPER-NOTES item 5)."""
    signed_action_obs: bool = False
    """The observation's last entry: False (the paper's eq. 6), abs(N_a) / na_max in [0, 1]; True, the signed
    N_a / na_max in [-1, 1] of the command just applied (> 0: right turn). ``action_rate_cost`` needs it: the
    state must show the command that the next change is measured from."""
    action_rate_cost: float = 0.0
    """c >= 0: every decision also pays -c abs(N_a(t) - N_a(t-1)) / na_max (N_a = 0 before the first decision),
    outside the potential, so it changes the optimum: a command that chatters pays up to 2c a decision, the
    minimum-time flight (one saturated turn, then straight) about 2c in all. 0 (the default): the paper's reward.
    Needs ``signed_action_obs``."""
    last_command_obs: bool = True
    """True (the paper's eq. 6): the observation shows the command just applied (abs(N_a) / na_max, or signed with
    ``signed_action_obs``). False: that entry is left out, so the policy sees only where the target is and cannot
    key a command on the one before. Needs ``w_overload=0`` under ``reward=shaped`` (the potential's overload term
    would depend on a command the state no longer shows) and no ``signed_action_obs`` / ``action_rate_cost``."""
    overload_cost: float = 0.0
    """c >= 0: every decision also pays -c abs(N_a) / na_max, outside the potential: eq. (11)'s overload term as a
    cost that the shaping does not cancel. A turn pays c per decision whatever its rate, so in effect c times the
    heading change over w dt (a slower turn takes longer and pays the same); a command that chatters while the
    aircraft flies straight pays up to c every decision for nothing. 0 (the default): the paper's reward."""
    time_cost: float = 0.0
    """c >= 0: every decision also pays -c, outside the potential: a price on time itself. It keeps the sparse
    problem's optimum (the shortest successful flight pays least), and adds c (1 - gamma^T) / (1 - gamma) of
    return against a flight of T decisions, so the critic sees longer flights cost more than gamma^T alone
    says. c <= 1 - gamma would keep leaving the arena (-1) no better than flying to the time limit; in the
    default arena no episode can leave it (the target is 19 km or more from every edge, an episode flies 16 km
    at most), so a larger c buys no escape. 0 (the default): the paper's reward."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_reach(self)
        if not isinstance(self.signed_action_obs, bool):
            raise _fail("signed_action_obs", "true or false", self.signed_action_obs)
        self.action_rate_cost = _non_negative("action_rate_cost", self.action_rate_cost)
        self.overload_cost = _non_negative("overload_cost", self.overload_cost)
        self.time_cost = _non_negative("time_cost", self.time_cost)
        if not isinstance(self.last_command_obs, bool):
            raise _fail("last_command_obs", "true or false", self.last_command_obs)
        if not self.last_command_obs:
            if self.signed_action_obs:
                raise _fail("signed_action_obs", "false when last_command_obs is false (no entry to sign)", True)
            if self.reward is RewardForm.SHAPED and self.w_overload != 0:
                raise _fail(
                    "w_overload",
                    "0 when last_command_obs is false under reward=shaped (the potential would depend on a command "
                    "the state does not show)",
                    self.w_overload,
                )
        if self.action_rate_cost > 0 and not self.signed_action_obs:
            raise _fail(
                "action_rate_cost",
                "0 unless signed_action_obs is true (the cost depends on the last command, which abs(N_a) hides)",
                self.action_rate_cost,
            )


@dataclass
class AttitudeParams(FlightParams):
    """Attitude task (paper sections 2.3(3), 2.4(2), 4.2): turn onto a target heading within a tolerance.

    The aircraft starts at the arena centre at mid-height; target heading and start heading are uniform in
    [-pi, pi); the start heading is drawn uniformly among the headings more than ``heading_tolerance`` off
    the target (so no episode starts finished), which leaves it uniform on the circle outside that arc.
    """

    heading_tolerance: float = math.radians(3.0)
    """delta_psi^min of eq. (12) [rad]: 3 deg (paper section 4.2). Must be in (0, pi)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.heading_tolerance = _open_half_turn("heading_tolerance", self.heading_tolerance)


@dataclass
class EndpointParams(PositionParams):
    """Endpoint task (the paper's title: sections 2.3 and Fig. 2 define X_TGT and psi_T together): fly into the
    ring D_T <= d_min around a fixed point *on* a heading within ``heading_tolerance`` of psi_T.

    Target at the arena centre, psi_T uniform in [-pi, pi); starts as the position task's (distance uniform in
    [start_distance_min, start_distance_max], bearing and heading uniform). Entering the ring off heading does
    not end the episode: the aircraft may turn inside it.
    """

    max_steps: int = 800
    """Decisions per episode: 80 s, not the paper's 50, so that every start can be flown with margin: over 100k
    sampled starts the longest optimal time (:func:`ddpg_uav.reference.optimum.endpoint_min_time`) is under 0.8 of it
    (docs/endpoint.md)."""
    d_max: float = 16_000.0
    """Observation scale and D_T^max of eq. (11) [m]: one episode's flight distance (800 x 0.1 s x 200 m/s)."""
    heading_tolerance: float = math.radians(10.0)
    """Entry heading tolerance [rad]: 10 deg, an approach corridor a guidance loop can hold; the attitude task's
    3 deg inside a 500 m ring would ask for a heading to within 52 m of lateral drift per km. In (0, pi)."""
    w_heading: float = 0.5
    """Weight of eq. (13) in the ``heading_fade`` potential, in [0, 1] (see EndpointVectorEnv: it fades in near
    the ring)."""
    heading_range: float = 3_000.0
    """Distance [m] inside which the heading term of the ``heading_fade`` potential counts, linearly from 0 at
    heading_range to full at the target: far away the aircraft should point at the target, not along psi_T
    (about 3 turn radii)."""
    potential: EndpointPotential = EndpointPotential.APPROACH_PATH
    """The shaping potential under ``reward=shaped`` (:class:`EndpointPotential`); ``approach_path`` ignores
    ``w_heading`` and ``heading_range``, which are ``heading_fade``'s. Either way the optimal policy is the
    sparse +-1 problem's."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.heading_tolerance = _open_half_turn("heading_tolerance", self.heading_tolerance)
        self.w_heading = _unit("w_heading", self.w_heading)
        self.heading_range = _positive("heading_range", self.heading_range)
        self.potential = _enum("potential", EndpointPotential, self.potential)


@dataclass
class Position3DParams(FlightParams):
    """The 3-D position task (issue 47, ``UAVPosition3D-v0``): fly into the sphere of radius d_min around a point,
    the climb free at constant speed (``ddpg_uav.sim.climb_model``). ``speed``, ``na_max``, ``dt``, ``g``, the arena
    and the reward form are :class:`FlightParams`'; ``turn_model=paper`` and ``step_turn_obs`` do not apply.

    Target at the arena centre (mid-height). Start at a horizontal distance uniform in [start_distance_min,
    start_distance_max], uniform bearing and heading, level, at the target's altitude less a difference uniform
    in [-altitude_difference_max, altitude_difference_max]: with the defaults some starts must spiral.
    """

    max_steps: int = 800
    """Decisions per episode: 80 s (the planar position task's 50 s leave no time for a spiral)."""
    nv_max: float = 2.0
    """The overload a_v = 1 adds to N_y cos(gamma_c) [g]: dtheta/dt = g nv_max a_v / v, 5.6 deg/s at 200 m/s."""
    theta_max: float = math.radians(30.0)
    """Largest abs(theta) [rad], in (0, pi/2): the flight-path angle a_v is cut to keep (30 deg)."""
    d_min: float = 500.0
    """Radius of the success sphere [m] (3-D distance), the planar tasks' D_min."""
    d_max: float = 16_000.0
    """Observation scale and D_T^max of eq. (11) [m]: one episode's flight distance (800 x 0.1 s x 200 m/s)."""
    w_distance: float = 0.5
    """omega_D of eq. (11), in [0, 1]."""
    w_overload: float = 0.5
    """omega_N of eq. (11), in [0, 1], on the lateral overload abs(a_h) na_max."""
    start_distance_min: float = 2_000.0
    """Closest horizontal start distance [m]; > d_min."""
    start_distance_max: float = 6_000.0
    """Farthest horizontal start distance [m]."""
    altitude_difference_max: float = 2_000.0
    """Start altitude = target altitude - uniform in [-this, this] [m]; >= 0 and < arena_height / 2, so that every
    start lies between the ground and the ceiling (arena_height)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.turn_model is not TurnModel.COORDINATED:
            raise _fail("turn_model", "coordinated for the 3-D tasks (their action sets both overloads)", "paper")
        if self.step_turn_obs:
            raise _fail("step_turn_obs", "false for the 3-D tasks (they have no turn-step entries)", True)
        self.nv_max = _positive("nv_max", self.nv_max)
        if isinstance(self.theta_max, bool) or not isinstance(self.theta_max, Real):
            raise _fail("theta_max", "in (0, pi/2) rad", self.theta_max)
        if not 0.0 < float(self.theta_max) < 0.5 * math.pi:
            raise _fail("theta_max", "in (0, pi/2) rad", self.theta_max)
        self.theta_max = float(self.theta_max)
        _check_reach(self)
        self.altitude_difference_max = _non_negative("altitude_difference_max", self.altitude_difference_max)
        if self.altitude_difference_max >= self.flight_altitude:
            raise _fail(
                "altitude_difference_max", f"< arena_height / 2 ({self.flight_altitude})", self.altitude_difference_max
            )

    @property
    def max_pitch_rate(self) -> float:
        """Fastest change of theta, g nv_max / v [rad/s]."""
        return self.g * self.nv_max / self.speed


@dataclass
class Endpoint3DParams(Position3DParams):
    """The 3-D endpoint task (``UAVEndpoint3D-v0``): the sphere of :class:`Position3DParams` entered on a heading
    psi_c within ``heading_tolerance`` of psi_T (uniform per episode)."""

    max_steps: int = 1_000
    """Decisions per episode: 100 s."""
    d_max: float = 20_000.0
    """Observation scale and D_T^max of eq. (11) [m]: one episode's flight distance."""
    heading_tolerance: float = math.radians(10.0)
    """Entry heading tolerance [rad], the planar endpoint task's 10 deg. In (0, pi)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.heading_tolerance = _open_half_turn("heading_tolerance", self.heading_tolerance)


class TargetMotion(str, Enum):
    """How the target aircraft of the moving-target tasks flies (``ddpg_uav.sim.target_motion``)."""

    STRAIGHT = "straight"
    """A constant heading."""
    TURN = "turn"
    """A constant turn rate g N_T / v_T, N_T uniform in [-target_na_max, target_na_max] per episode."""
    WEAVE = "weave"
    """A sinusoidal heading psi_T(t) = psi_mean + a sin(2 pi t / P + phase), a, P and the phase drawn per episode."""
    EVADE = "evade"
    """Straight, until we are in its rear hemisphere within ``evade_range``: then a full-rate turn away from our
    side (g target_na_max / v_T), held while we stay there; straight again once we are not."""
    MIXED = "mixed"
    """Each episode one of the four above, uniformly (the training default)."""
    straight = "straight"  # lower-case aliases for OmegaConf, see TurnModel
    turn = "turn"
    weave = "weave"
    evade = "evade"
    mixed = "mixed"


@dataclass
class InterceptParams(PositionParams):
    """Intercept task (``UAVIntercept-v0``): reach within d_min of a target aircraft that flies at a constant speed.

    Our aircraft is the position task's (eqs. 3-5, the coordinated turn, the same integrator); the target flies
    level at the same height at speed_ratio * speed, speed_ratio uniform in [target_speed_min, target_speed_max],
    as ``target_motion`` says. The target starts at the arena centre with a uniform heading; we start as in the
    position task (``start_distance`` from it, uniform bearing and heading). Success: range <= d_min, any heading.
    """

    max_steps: int = 1_500
    """Decisions per episode: 150 s. A first choice: the guidance laws' median flights take 25-100 s
    (docs/intercept.md); the worst start's optimum (:func:`ddpg_uav.reference.capture.capture_time`) against it is
    not yet measured."""
    arena_x: float = 100_000.0
    """Arena extent north [m]: 100 km, so that 150 s of flight at 200 m/s from the centre stays inside."""
    arena_z: float = 100_000.0
    """Arena extent east [m]: as arena_x."""
    d_max: float = 10_000.0
    """Observation scale of the range and D_T^max of eq. (11) [m] (eq. 11's distance term is not clipped)."""
    start_distance_max: float = 5_000.0
    """Farthest start [m] from the target."""
    target_speed_min: float = 0.4
    """Slowest target, as a fraction of our speed (issue 48: uniform in [0.4, 0.8])."""
    target_speed_max: float = 0.8
    """Fastest target, as a fraction of our speed; < 1, or a tail chase never closes."""
    target_motion: TargetMotion = TargetMotion.MIXED
    """How the target flies (:class:`TargetMotion`); ``mixed`` draws one of the four per episode."""
    target_na_max: float = 2.0
    """The target's largest lateral load [g]: its evasive turn, and the bound of the ``turn`` motion's load."""
    weave_amplitude_min: float = math.radians(10.0)
    """Smallest amplitude a of the ``weave`` heading [rad]."""
    weave_amplitude_max: float = math.radians(30.0)
    """Largest amplitude of the ``weave`` heading [rad]; a 2 pi / weave_period_min must be within the target's
    turn rate g target_na_max / v_T at its fastest."""
    weave_period_min: float = 30.0
    """Shortest period P of the ``weave`` [s]."""
    weave_period_max: float = 60.0
    """Longest period of the ``weave`` [s]."""
    evade_range: float = 3_000.0
    """The ``evade`` target turns away once we are in its rear hemisphere within this range [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.target_speed_min = _unit("target_speed_min", self.target_speed_min, open_low=True)
        self.target_speed_max = _unit("target_speed_max", self.target_speed_max, open_low=True)
        if self.target_speed_max >= 1.0:
            raise _fail(
                "target_speed_max",
                "< 1 (a target as fast as we are is never caught from behind)",
                self.target_speed_max,
            )
        if self.target_speed_max < self.target_speed_min:
            raise _fail("target_speed_max", f">= target_speed_min ({self.target_speed_min})", self.target_speed_max)
        self.target_motion = _enum("target_motion", TargetMotion, self.target_motion)
        self.target_na_max = _positive("target_na_max", self.target_na_max)
        self.weave_amplitude_min = _non_negative("weave_amplitude_min", self.weave_amplitude_min)
        self.weave_amplitude_max = _open_half_turn("weave_amplitude_max", self.weave_amplitude_max)
        if self.weave_amplitude_max < self.weave_amplitude_min:
            raise _fail(
                "weave_amplitude_max", f">= weave_amplitude_min ({self.weave_amplitude_min})", self.weave_amplitude_max
            )
        self.weave_period_min = _positive("weave_period_min", self.weave_period_min)
        self.weave_period_max = _positive("weave_period_max", self.weave_period_max)
        if self.weave_period_max < self.weave_period_min:
            raise _fail("weave_period_max", f">= weave_period_min ({self.weave_period_min})", self.weave_period_max)
        peak = self.weave_amplitude_max * 2.0 * math.pi / self.weave_period_min
        if peak > self.target_turn_rate_min * (1.0 + 1e-12):
            raise _fail(
                "weave_amplitude_max",
                f"<= {self.target_turn_rate_min * self.weave_period_min / (2 * math.pi):.4f} rad (the weave's peak "
                f"rate a 2 pi / weave_period_min must be within the target's turn rate at its fastest)",
                self.weave_amplitude_max,
            )
        self.evade_range = _positive("evade_range", self.evade_range)

    @property
    def target_turn_rate_min(self) -> float:
        """The target's full turn rate g target_na_max / v_T at its fastest (v_T = target_speed_max * speed) [rad/s]."""
        return self.g * self.target_na_max / (self.target_speed_max * self.speed)


@dataclass
class TailEntryParams(InterceptParams):
    """Tail-entry task (``UAVTailEntry-v0``): the intercept task, but success needs its six o'clock: range <= d_min
    with us in the target's rear hemisphere and our heading within ``heading_tolerance`` of the target's."""

    heading_tolerance: float = math.radians(10.0)
    """Largest abs(wrap(psi_T - psi_c)) at the entry [rad]: 10 deg (issue 48). In (0, pi)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.heading_tolerance = _open_half_turn("heading_tolerance", self.heading_tolerance)


def _check_reach(p: Union[PositionParams, Position3DParams]) -> None:
    """The checks of a reach-a-point task's fields (the planar and the 3-D position tasks share them): the success
    radius, the observation scale, eq. (11)'s weights and the start distances, in that order."""
    p.d_min = _positive("d_min", p.d_min)
    p.d_max = _positive("d_max", p.d_max)
    p.w_distance = _unit("w_distance", p.w_distance)
    p.w_overload = _unit("w_overload", p.w_overload)
    p.start_distance_min = _positive("start_distance_min", p.start_distance_min)
    p.start_distance_max = _positive("start_distance_max", p.start_distance_max)
    if p.start_distance_min <= p.d_min:
        raise _fail("start_distance_min", f"> d_min ({p.d_min})", p.start_distance_min)
    if p.start_distance_max < p.start_distance_min:
        raise _fail("start_distance_max", f">= start_distance_min ({p.start_distance_min})", p.start_distance_max)
    half = 0.5 * min(p.arena_x, p.arena_z)
    if p.start_distance_max >= half:
        raise _fail("start_distance_max", f"< half the arena's smaller side ({half})", p.start_distance_max)

"""Outer-loop autopilot that flies the point-mass action N_a as a level coordinated turn on a 6-DoF aircraft.

The point mass of :mod:`ddpg_uav.sim.dynamics` turns at bank angle ``atan(N_a)`` and load factor
``sqrt(1 + N_a^2)`` with its flight-path angle held at zero. A 6-DoF aircraft has to be flown there: this
module maps (commanded N_a, measured bank, roll rate, load factor, altitude, vertical speed, airspeed) to
normalised stick / throttle commands, in three decoupled loops run at every JSBSim frame:

* **bank** (aileron): roll-rate command ``p_cmd = clip(K_phi (phi_cmd - phi), +-P_MAX)``, sent as the
  F-16 FCS's normalised roll-rate input ``p_cmd * ROLL_RATE_NORM`` plus a roll-rate damping term;
* **load factor** (elevator): ``n_cmd = sqrt(1 + N_a^2) + dn_alt / max(cos phi, COS_PHI_MIN)``, where
  ``dn_alt`` is the altitude / vertical-speed hold (a PI on the vertical-speed error, whose set point is a
  P on the altitude error), divided by ``cos phi`` because only the vertical component ``n cos phi`` of the
  extra lift climbs; then a PI on ``n_cmd - n`` on top of the trimmed elevator;
* **speed** (throttle): a PI on the airspeed error on top of the trimmed throttle, allowed into the
  afterburner range (the F-16's ``fcs/throttle-cmd-norm`` above 0.5) because a 4.1 g turn needs it.

Rudder stays at 0: the F-16 FCS's yaw channel already damps yaw and zeroes lateral acceleration.

Sign conventions here are JSBSim's: bank ``phi`` > 0 right wing down, roll rate ``p`` > 0 rolling right,
load factor ``n`` = +1 in level flight (``accelerations/Nz``), vertical speed > 0 climbing, aileron > 0 rolls
right, elevator < 0 pulls (nose up). N_a > 0 is a right turn, as in the point mass.

Only the standard library here (``math``, ``dataclasses``), so the control laws are testable without
JSBSim; :mod:`ddpg_uav.jsbsim.aircraft` wires them to the aircraft. Gains and how they were tuned: the
dataclass fields below, and docs/jsbsim-autopilot.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final, NamedTuple

__all__ = [
    "G",
    "NA_MAX",
    "PID",
    "Measurement",
    "ControlCommand",
    "LevelTurnAutopilot",
    "bank_command",
    "load_factor_command",
]

G: Final[float] = 9.81
"""Gravitational acceleration [m/s^2]; the same value as :data:`ddpg_uav.sim.dynamics.G`."""

NA_MAX: Final[float] = 4.0
"""Largest |N_a| [g] the point mass flies (``na_max``); larger commands are clipped to it."""


def bank_command(na: float, na_max: float = NA_MAX) -> float:
    """Bank angle [rad] of the point mass's coordinated level turn at lateral overload ``na`` [g]: atan(N_a).

    ``na`` is clipped to +-``na_max`` (the action range); > 0 is a right turn, i.e. right wing down.
    """
    _check_finite(na, "na")
    return math.atan(min(max(na, -na_max), na_max))


def load_factor_command(na: float, na_max: float = NA_MAX) -> float:
    """Load factor [g] of the point mass's coordinated level turn at ``na`` [g]: sqrt(1 + N_a^2).

    That is the lift over weight that keeps a turn at bank atan(N_a) level (vertical component 1 g,
    horizontal component N_a g); ``na`` is clipped to +-``na_max``.
    """
    _check_finite(na, "na")
    na = min(max(na, -na_max), na_max)
    return math.sqrt(1.0 + na * na)


def _check_finite(value: float, name: str) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


@dataclass
class PID:
    """Discrete PI(D) controller with output limits and conditional-integration anti-windup.

    ``u = bias + kp e + ki I + kd d``, clipped to [``out_min``, ``out_max``], with ``I`` the running integral
    of ``e`` [error unit * s]. ``d`` is passed in (a measured rate, e.g. roll rate) rather than differenced
    from ``e``, so a step in the set point gives no derivative kick. The integral only accumulates while the
    output is not saturated in the direction the error pushes (it would otherwise wind up during a long
    saturation, e.g. full afterburner in a max-rate turn, and overshoot afterwards). Units of the gains are
    those of the output per unit of the error; each user says them.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    out_min: float = -math.inf
    out_max: float = math.inf
    integral: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "integral"):
            _check_finite(getattr(self, name), name)
        if not self.out_min < self.out_max:
            raise ValueError(f"PID needs out_min < out_max, got {self.out_min} and {self.out_max}")

    def update(self, error: float, dt: float, derivative: float = 0.0, bias: float = 0.0) -> float:
        """One step of ``dt`` [s]: the clipped output for ``error`` (and the measured ``derivative``)."""
        candidate = self.integral + error * dt
        u = bias + self.kp * error + self.ki * candidate + self.kd * derivative
        clipped = _clip(u, self.out_min, self.out_max)
        # Conditional integration: keep the new integral unless the output is pinned and e pushes further.
        if clipped == u or (u > self.out_max) != (self.ki * error > 0.0):
            self.integral = candidate
        return clipped

    def reset(self, integral: float = 0.0) -> None:
        """Forget the accumulated error (start of a flight)."""
        self.integral = integral

    def state_dict(self) -> dict[str, float]:
        """The controller's one piece of state (the integral), for checkpoints and exact replays."""
        return {"integral": self.integral}

    def load_state_dict(self, state: dict[str, float]) -> None:
        """Restore what :meth:`state_dict` returned."""
        value = float(state["integral"])
        _check_finite(value, "integral")
        self.integral = value


class Measurement(NamedTuple):
    """What the autopilot reads from the aircraft each frame (JSBSim's signs, SI units)."""

    bank: float
    """Bank (roll) angle phi [rad], > 0 right wing down (``attitude/phi-rad``)."""
    roll_rate: float
    """Body roll rate p [rad/s], > 0 rolling right (``velocities/p-rad_sec``)."""
    load_factor: float
    """Normal load factor [g], +1 in level flight (``accelerations/Nz``, body z-axis at the CG)."""
    turn_rate: float
    """Heading rate [rad/s], > 0 turning right (clockwise seen from above): JSBSim's psi-dot,
    (q sin(phi) + r cos(phi)) / cos(theta)."""
    altitude: float
    """Altitude above sea level [m] (``position/h-sl-ft`` * 0.3048)."""
    vertical_speed: float
    """Rate of climb [m/s], > 0 up (``velocities/h-dot-fps`` * 0.3048)."""
    airspeed: float
    """True airspeed [m/s] (``velocities/vt-fps`` * 0.3048)."""


class ControlCommand(NamedTuple):
    """Normalised commands for the F-16 FCS inputs ``fcs/*-cmd-norm``."""

    aileron: float
    """Roll-rate command in [-1, 1]; > 0 rolls right (1 = the FCS's 1/0.31821 = 3.14 rad/s)."""
    elevator: float
    """Pitch / g command in [-1, 0.44] (the FCS's own limiter); < 0 pulls."""
    throttle: float
    """Throttle in [0, 1]; 0.5 is military power, above it the afterburner."""
    rudder: float
    """Yaw command in [-1, 1]; 0: the FCS coordinates the turn."""


@dataclass
class LevelTurnAutopilot:
    """Flies N_a as a level coordinated turn: bank atan(N_a), load factor sqrt(1 + N_a^2) + altitude hold,
    throttle on speed.

    Call :meth:`reset` at the start of each flight with the references (altitude, speed) and the trimmed
    elevator / throttle, then :meth:`command` once per simulation frame. The gains were tuned by hand on
    JSBSim's F-16 at 2500 m and 200 m/s (``python -m ddpg_uav.jsbsim.aircraft`` prints the figures they give):
    bank first (roll-in to 95 % of atan(4) = 76 deg in 1.6 s, 3.5 deg over the settled bank), then the
    turn-rate trim, then the altitude hold
    in the sustained N_a = 4 turn (smallest altitude band without a pitch oscillation), then the throttle.
    """

    na_max: float = NA_MAX
    """Largest |N_a| [g] flown; commands beyond it are clipped."""
    bank_pid: PID = field(
        default_factory=lambda: PID(kp=4.0, ki=1.0, out_min=-math.radians(180.0), out_max=math.radians(180.0))
    )
    """Bank error [rad] -> roll-rate command [rad/s]: kp [1/s] (a ~0.25 s time constant, picked by hand and not
    swept: the 180 deg/s limit, not kp, sets most of the rise), ki [1/s^2] (removes the few degrees of steady
    bank error the sideslip's rolling moment leaves against the FCS's P-only roll loop; before it the N_a = 4
    turn settled at 74 deg); limited to +-180 deg/s, which reaches 76 deg in about 1.6 s with the FCS's lag."""
    turn_rate_pid: PID = field(
        default_factory=lambda: PID(kp=0.5, ki=0.3, out_min=-math.radians(8.0), out_max=math.radians(8.0))
    )
    """Turn-rate error [rad/s] (g N_a / v minus the measured one) -> bank trim [rad] added to atan(N_a): kp [s],
    ki [1 (rad per rad/s of error per s)], +-8 deg. The 6-DoF aircraft's resultant force is not tilted exactly by
    its body bank (a residual sideslip's side force tilts it ~2-3 deg at N_a = 4), so atan(N_a) of body bank
    turns ~1.5 deg/s slower than the point mass; this slow PI adds the missing bank (~2.3 deg at N_a = 4). Tuned
    from ki = 0.6 alone, which left a 4 deg bank oscillation, to kp = 0.5, ki = 0.3: bank within 0.3 deg, turn
    rate within 1 % of 11.2 deg/s. It integrates only while the bank is within ``turn_trim_window`` of its
    command, so the roll-in does not wind it up."""
    turn_trim_window: float = math.radians(5.0)
    """Bank error [rad] beyond which the turn-rate trim holds its value."""
    k_roll_damp: float = 0.05
    """Measured roll rate -> aileron [1/(rad/s)], subtracted: damps the roll-in on top of the FCS's own loop."""
    roll_rate_norm: float = 0.31821
    """The F-16 FCS's roll-rate normalisation (``fcs/roll-rate-norm`` gain) [1/(rad/s)]: aileron per rad/s."""
    k_altitude: float = 0.5
    """Altitude error -> vertical-speed set point [1/s] (a 2 s time constant; with ``vs_pid`` kp a 2nd-order
    altitude loop of ~0.7 rad/s and damping ~0.7; 0.3 with kp 0.04 oscillated at a 16 s period, +-20 m)."""
    max_climb_rate: float = 20.0
    """Vertical-speed set point limit [m/s]."""
    vs_pid: PID = field(default_factory=lambda: PID(kp=0.1, ki=0.02, out_min=-2.0, out_max=2.0))
    """Vertical-speed error [m/s] -> extra vertical load factor [g]: kp [g/(m/s)], ki [g/m]; +-2 g."""
    cos_bank_min: float = 0.15
    """Floor on cos(bank) when the vertical correction is divided by it (beyond 81 deg it would blow up; the
    trimmed N_a = 4 turn flies 78.3 deg, cos 0.20)."""
    n_pid: PID = field(default_factory=lambda: PID(kp=0.3, ki=1.0, out_min=-0.44, out_max=1.0))
    """Load-factor error [g] -> pull = minus the elevator command: kp [1/g], ki [1/(g s)]; its limits are the
    FCS's elevator range [-1, 0.44] negated, so the anti-windup sees the real saturation."""
    speed_pid: PID = field(default_factory=lambda: PID(kp=0.05, ki=0.02, out_min=0.0, out_max=1.0))
    """Airspeed error [m/s] -> throttle in [0, 1] around the trim: kp [1/(m/s)], ki [1/m]."""
    yaw_damper_cancel: float = 9.54
    """Steady-turn yaw rate -> rudder command, subtracted [1/(rad/s)]. The F-16 FCS's yaw damper feeds back
    ``100 r`` (``fcs/yaw-rate-norm`` above 150 ft/s) through a P of 0.1055, with no washout: in a steady turn
    (r = g sin(phi) / v) it holds full opposite rudder and the aircraft flies sideslipping at a lower turn
    rate than its bank implies. Its surface is ``1.1055 cmd + 10.55 r``, so ``cmd = -10.55 / 1.1055 r_turn``
    cancels it at the turn's own rate and leaves its damping of deviations from that rate."""
    altitude_ref: float = 2500.0
    """Altitude to hold [m]; set by :meth:`reset`."""
    speed_ref: float = 200.0
    """Airspeed to hold [m/s]; set by :meth:`reset`."""
    elevator_trim: float = 0.0
    """Elevator command of the straight-and-level trim (the pitch trim lives in ``fcs/pitch-trim-cmd-norm``
    on the F-16, so 0 there)."""
    throttle_trim: float = 0.27
    """Throttle of the straight-and-level trim (0.27 on the F-16 at 2500 m, 200 m/s)."""
    _bank_trim: float = field(default=0.0, init=False, repr=False)  # the turn-rate trim's last output [rad]

    def reset(self, altitude_ref: float, speed_ref: float, elevator_trim: float, throttle_trim: float) -> None:
        """Start a flight: hold ``altitude_ref`` [m] and ``speed_ref`` [m/s] from the given trim, integrals zero."""
        for name, value in (
            ("altitude_ref", altitude_ref),
            ("speed_ref", speed_ref),
            ("elevator_trim", elevator_trim),
            ("throttle_trim", throttle_trim),
        ):
            _check_finite(value, name)
        self.altitude_ref, self.speed_ref = altitude_ref, speed_ref
        self.elevator_trim, self.throttle_trim = elevator_trim, throttle_trim
        for pid in (self.turn_rate_pid, self.bank_pid, self.vs_pid, self.n_pid, self.speed_pid):
            pid.reset()
        self._bank_trim = 0.0

    def load_factor_target(self, na: float, m: Measurement, dt: float) -> float:
        """Load factor to fly [g]: level flight at the bank now flown, plus the altitude hold over cos(bank).

        The feed-forward is ``1 / cos(phi)`` of the measured bank, clipped to [1, sqrt(1 + N_a^2)] (N_a the
        clipped command): at the commanded bank atan(N_a) that is exactly the point mass's sqrt(1 + N_a^2), and
        while the bank is still rolling in it is the load factor that keeps that bank level, where the full
        sqrt(1 + N_a^2) from the first frame would climb (it did: +37 m in the roll-in, then a -1 g push-over).
        """
        cos_bank = max(math.cos(m.bank), self.cos_bank_min)
        level = min(max(1.0 / cos_bank, 1.0), load_factor_command(na, self.na_max))
        climb_ref = _clip(self.k_altitude * (self.altitude_ref - m.altitude), -self.max_climb_rate, self.max_climb_rate)
        return level + self.vs_pid.update(climb_ref - m.vertical_speed, dt) / cos_bank

    def bank_trim(self, na: float, m: Measurement, dt: float) -> float:
        """Bank [rad] to add to atan(N_a) so that the heading turns at the point mass's g N_a / v."""
        trim = self.turn_rate_pid
        if abs(bank_command(na, self.na_max) + self._bank_trim - m.bank) >= self.turn_trim_window:
            # Rolling in or out, the heading lags the bank: hold the integral (a zero error does not move it).
            self._bank_trim = trim.update(0.0, dt)
        else:
            turn_rate_ref = G * min(max(na, -self.na_max), self.na_max) / max(m.airspeed, 1.0)
            self._bank_trim = trim.update(turn_rate_ref - m.turn_rate, dt)
        return self._bank_trim

    def command(self, na: float, m: Measurement, dt: float) -> ControlCommand:
        """The normalised commands for this frame of ``dt`` [s] while flying ``na`` [g] (> 0 right turn)."""
        _check_finite(na, "na")
        bank_ref = bank_command(na, self.na_max) + self.bank_trim(na, m, dt)
        roll_rate_cmd = self.bank_pid.update(bank_ref - m.bank, dt)
        aileron = _clip(roll_rate_cmd * self.roll_rate_norm - self.k_roll_damp * m.roll_rate, -1.0, 1.0)
        n_error = self.load_factor_target(na, m, dt) - m.load_factor
        elevator = -self.n_pid.update(n_error, dt, bias=-self.elevator_trim)
        throttle = self.speed_pid.update(self.speed_ref - m.airspeed, dt, bias=self.throttle_trim)
        # The yaw rate of a coordinated turn at the measured bank and speed: g sin(phi) / v.
        yaw_rate_turn = G * math.sin(m.bank) / max(m.airspeed, 1.0)
        rudder = _clip(-self.yaw_damper_cancel * yaw_rate_turn, -1.0, 1.0)
        return ControlCommand(aileron=aileron, elevator=elevator, throttle=throttle, rudder=rudder)

    def state_dict(self) -> dict[str, dict[str, float] | float]:
        """References, trims and the three integrals: what a checkpoint needs to continue a flight."""
        return {
            "altitude_ref": self.altitude_ref,
            "speed_ref": self.speed_ref,
            "elevator_trim": self.elevator_trim,
            "throttle_trim": self.throttle_trim,
            "turn_rate_pid": self.turn_rate_pid.state_dict(),
            "bank_pid": self.bank_pid.state_dict(),
            "vs_pid": self.vs_pid.state_dict(),
            "n_pid": self.n_pid.state_dict(),
            "speed_pid": self.speed_pid.state_dict(),
        }

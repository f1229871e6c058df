"""The point-mass command N_a flown on JSBSim's F-16 (ddpg_uav.jsbsim): the autopilot's control laws without
JSBSim, then (skipped where JSBSim is not installed) trim hold, bank step, sustained max-rate turn, reversal
and the frame conventions. The bounds are the figures of docs/jsbsim-autopilot.md with a margin."""

from __future__ import annotations

import ast
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ddpg_uav.jsbsim.autopilot import (
    PID,
    G,
    LevelTurnAutopilot,
    Measurement,
    bank_command,
    load_factor_command,
)
from ddpg_uav.sim.dynamics import G as POINT_MASS_G

ATAN4_DEG = math.degrees(math.atan(4.0))
START = np.array([200.0, 0.0, 0.0, 0.0, 2500.0, 0.0])


def level(**overrides: float) -> Measurement:
    values = dict(
        bank=0.0, roll_rate=0.0, load_factor=1.0, turn_rate=0.0, altitude=2500.0, vertical_speed=0.0, airspeed=200.0
    )
    values.update(overrides)
    return Measurement(**values)


# ---------------------------------------------------------------- autopilot, no JSBSim


def test_autopilot_module_does_not_import_jsbsim() -> None:
    path = Path(__file__).resolve().parent.parent / "ddpg_uav" / "jsbsim" / "autopilot.py"
    imported = {
        alias.name.split(".")[0]
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in (node.names if isinstance(node, ast.Import) else [ast.alias(node.module or "")])
    }
    assert "jsbsim" not in imported
    assert imported <= {"__future__", "math", "dataclasses", "typing"}


def test_level_turn_commands_match_the_point_mass() -> None:
    assert G == POINT_MASS_G
    assert bank_command(0.0) == 0.0
    assert math.degrees(bank_command(4.0)) == pytest.approx(ATAN4_DEG)
    assert bank_command(-4.0) == -bank_command(4.0)
    assert bank_command(9.0) == bank_command(4.0)  # clipped to na_max
    assert load_factor_command(4.0) == pytest.approx(math.sqrt(17.0))
    assert load_factor_command(-2.0) == pytest.approx(math.sqrt(5.0))
    assert load_factor_command(0.0) == 1.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_na_is_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="na must be finite"):
        bank_command(bad)
    with pytest.raises(ValueError, match="na must be finite"):
        LevelTurnAutopilot().command(bad, level(), 1 / 120)


def test_pid_anti_windup_and_state() -> None:
    pid = PID(kp=1.0, ki=1.0, out_min=-1.0, out_max=1.0)
    for _ in range(100):  # saturated high with the error pushing further: the integral must not grow
        assert pid.update(5.0, 0.1) == 1.0
    assert pid.integral == 0.0
    assert pid.update(-0.5, 0.1) == pytest.approx(-0.55)  # integrates again once the error reverses
    state = pid.state_dict()
    other = PID(kp=1.0, ki=1.0, out_min=-1.0, out_max=1.0)
    other.load_state_dict(state)
    assert other.integral == pid.integral
    pid.reset()
    assert pid.integral == 0.0
    with pytest.raises(ValueError, match="out_min < out_max"):
        PID(kp=1.0, out_min=1.0, out_max=0.0)


def test_autopilot_signs() -> None:
    """From level trim: a right command rolls right, a left one left; low pulls up; slow opens the throttle."""
    ap = LevelTurnAutopilot()
    ap.reset(altitude_ref=2500.0, speed_ref=200.0, elevator_trim=0.0, throttle_trim=0.27)
    trim = ap.command(0.0, level(), 1 / 120)
    assert trim.aileron == 0.0 and trim.rudder == 0.0
    assert trim.elevator == pytest.approx(0.0) and trim.throttle == pytest.approx(0.27)
    assert ap.command(4.0, level(), 1 / 120).aileron > 0.0
    assert ap.command(-4.0, level(), 1 / 120).aileron < 0.0
    ap.reset(2500.0, 200.0, 0.0, 0.27)
    assert ap.command(0.0, level(altitude=2400.0), 1 / 120).elevator < 0.0  # < 0 pulls
    ap.reset(2500.0, 200.0, 0.0, 0.27)
    assert ap.command(0.0, level(airspeed=190.0), 1 / 120).throttle > 0.27
    banked = ap.command(4.0, level(bank=math.atan(4.0)), 1 / 120)
    assert banked.rudder < 0.0  # cancels the FCS yaw damper's opposition to a right turn's yaw rate


def test_load_factor_target_is_level_flight_at_the_bank_flown() -> None:
    ap = LevelTurnAutopilot()
    ap.reset(2500.0, 200.0, 0.0, 0.27)
    for bank_deg in (0.0, 30.0, 60.0, ATAN4_DEG):
        target = ap.load_factor_target(4.0, level(bank=math.radians(bank_deg)), 1 / 120)
        assert target == pytest.approx(min(1 / math.cos(math.radians(bank_deg)), math.sqrt(17.0)), rel=1e-9)
    # Below the reference altitude the target rises, by more when banked (only n cos(bank) climbs).
    flat = ap.load_factor_target(0.0, level(altitude=2490.0), 1 / 120) - 1.0
    ap.reset(2500.0, 200.0, 0.0, 0.27)
    steep = ap.load_factor_target(4.0, level(altitude=2490.0, bank=math.atan(4.0)), 1 / 120) - math.sqrt(17.0)
    assert 0.0 < flat < steep == pytest.approx(flat * math.sqrt(17.0))


def test_autopilot_state_dict_has_every_integral() -> None:
    ap = LevelTurnAutopilot()
    ap.reset(2500.0, 200.0, 0.0, 0.27)
    for _ in range(10):
        ap.command(2.0, level(altitude=2490.0, airspeed=195.0, bank=0.5), 1 / 120)
    state = ap.state_dict()
    assert {"turn_rate_pid", "bank_pid", "vs_pid", "n_pid", "speed_pid"} <= set(state)
    assert state["speed_pid"] != {"integral": 0.0}
    with pytest.raises(ValueError, match="altitude_ref must be finite"):
        ap.reset(math.nan, 200.0, 0.0, 0.27)


def test_missing_jsbsim_names_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    from ddpg_uav.jsbsim.aircraft import JSBSimAircraft

    monkeypatch.setitem(sys.modules, "jsbsim", None)  # makes `import jsbsim` raise ImportError
    with pytest.raises(ImportError, match=r"pip install 'ddpg-uav\[jsbsim\]'"):
        JSBSimAircraft()


# ---------------------------------------------------------------- on JSBSim's F-16


@pytest.fixture(scope="module")
def aircraft() -> Any:
    pytest.importorskip("jsbsim")
    from ddpg_uav.jsbsim.aircraft import JSBSimAircraft

    return JSBSimAircraft()


@pytest.fixture(scope="module")
def turn(aircraft: Any) -> np.ndarray:
    """1 s level, 30 s at N_a = +4 (right), 10 s at N_a = -4: rows of ddpg_uav.jsbsim.aircraft.fly."""
    from ddpg_uav.jsbsim.aircraft import fly

    return fly(aircraft, START, np.r_[np.zeros(10), np.full(300, 4.0), np.full(100, -4.0)])


def test_trim_holds_straight_and_level(aircraft: Any) -> None:
    from ddpg_uav.jsbsim.aircraft import fly

    r = fly(aircraft, START, np.zeros(100))
    assert r[0, 2:8] == pytest.approx(START, abs=1e-3)  # the trimmed start is the requested state
    assert np.all(np.abs(r[:, 2] - 200.0) < 0.5)  # measured 200.00..200.01 m/s
    assert np.all(np.abs(r[:, 6] - 2500.0) < 2.0)  # measured -0.00..+0.02 m
    assert np.ptp(np.degrees(r[:, 4])) < 0.5  # measured 0.04 deg
    assert np.all(np.abs(r[:, 3]) < 0.01)  # flight-path angle [rad]
    assert r[-1, 5] == pytest.approx(2000.0, rel=0.01)  # north at 200 m/s for 10 s: x grows, z stays
    assert abs(r[-1, 7]) < 5.0


def test_bank_step_response(turn: np.ndarray) -> None:
    t, bank = turn[:, 0], turn[:, 8]
    right = (t > 1.05) & (t < 31.05)
    rise = t[np.argmax(right & (bank >= 0.95 * ATAN4_DEG))] - 1.0
    assert rise <= 2.0  # measured 1.60 s
    assert bank[right].max() < ATAN4_DEG + 8.0  # measured peak 81.8 deg (+5.8)
    settled = right & (t > 11.0)
    assert np.all(np.abs(bank[settled] - ATAN4_DEG) < 0.05 * ATAN4_DEG)  # measured 78.15..78.40


def test_sustained_max_rate_turn(turn: np.ndarray) -> None:
    t = turn[:, 0]
    right = (t > 1.05) & (t < 31.05)
    settled = right & (t > 11.0)
    psi = np.unwrap(turn[:, 4])
    rate = np.degrees((psi[settled][-1] - psi[settled][0]) / (t[settled][-1] - t[settled][0]))
    point_mass = -math.degrees(POINT_MASS_G * 4.0 / 200.0)  # psi_c decreases in a right turn
    assert rate == pytest.approx(point_mass, rel=0.03)  # measured -11.09 vs -11.24 deg/s
    assert np.all(np.abs(turn[right, 6] - 2500.0) < 8.0)  # measured -2.4..+1.7 m
    assert np.all(np.abs(turn[right, 2] - 200.0) < 5.0)  # measured 197.2..202.0 m/s
    assert np.all(np.abs(turn[settled, 9] - math.sqrt(17.0)) < 0.4)  # measured 3.96..4.05 g


def test_reversal(turn: np.ndarray) -> None:
    t, bank = turn[:, 0], turn[:, 8]
    left = t > 31.05
    reach = t[np.argmax(left & (bank <= -0.95 * ATAN4_DEG))] - 31.0
    assert reach <= 2.6  # measured 2.10 s
    assert bank[left].min() > -ATAN4_DEG - 8.0  # measured -78.9 deg
    assert np.all(np.abs(turn[left, 6] - 2500.0) < 12.0)  # measured -1.4..+5.8 m
    assert np.all(np.abs(turn[left, 2] - 200.0) < 5.0)  # measured 197.1..201.8 m/s
    assert turn[-1, 10] > 5.0  # psi_c now increases: a left turn


def test_frame_conventions(aircraft: Any, turn: np.ndarray) -> None:
    from ddpg_uav.jsbsim.aircraft import fly

    assert turn[20, 4] < turn[10, 4] < 0.0 + 1e-3  # a right command decreases psi_c from north
    east = fly(aircraft, np.array([200.0, 0.0, -math.pi / 2, 1000.0, 2500.0, -3000.0]), np.zeros(20))
    assert east[0, 4] == pytest.approx(-math.pi / 2, abs=1e-3)
    assert east[0, 5] == pytest.approx(1000.0, abs=0.01) and east[0, 7] == pytest.approx(-3000.0, abs=0.01)
    assert east[-1, 7] - east[0, 7] == pytest.approx(400.0, rel=0.01)  # east: z grows by v t
    assert abs(east[-1, 5] - east[0, 5]) < 2.0
    assert aircraft.altitude == pytest.approx(2500.0, abs=2.0) and aircraft.airspeed == pytest.approx(200.0, abs=1.0)


def test_reset_is_deterministic(aircraft: Any) -> None:
    from ddpg_uav.jsbsim.aircraft import fly

    commands = np.r_[np.full(20, 4.0), np.full(10, -2.0)]
    first, second = fly(aircraft, START, commands), fly(aircraft, START, commands)
    np.testing.assert_allclose(first, second, rtol=0, atol=1e-6)


def test_bad_input(aircraft: Any) -> None:
    with pytest.raises(ValueError, match=r"state must have shape \(6,\)"):
        aircraft.reset(np.zeros(5))
    with pytest.raises(ValueError, match="state must be finite"):
        aircraft.reset(np.array([200.0, 0.0, math.nan, 0.0, 2500.0, 0.0]))
    aircraft.reset(START)
    with pytest.raises(ValueError, match="na must be finite"):
        aircraft.step(math.nan)
    with pytest.raises(ValueError, match="duration"):
        aircraft.step(0.0, duration=-0.1)

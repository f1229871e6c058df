"""The JSBSim autopilot's checks: ``python -m ddpg_uav.cli.jsbsim_checks`` flies the level hold, a step to
N_a = 4 and its reversal on the F-16 (docs/jsbsim-autopilot.md) and prints their figures."""

from __future__ import annotations

import math
import time

import numpy as np

from ddpg_uav.jsbsim.aircraft import JSBSimAircraft, fly


def main() -> None:
    """Fly the checks of docs/jsbsim-autopilot.md at 2500 m, 200 m/s and print their figures."""
    aircraft = JSBSimAircraft()
    start = np.array([200.0, 0.0, 0.0, 0.0, 2500.0, 0.0])
    target = math.degrees(math.atan(4.0))
    print(f"JSBSim {aircraft.aircraft}, frame {aircraft.sim_dt:.5f} s, decision 0.1 s, start {start.tolist()}")

    level = fly(aircraft, start, np.zeros(100))
    print(
        f"trim hold 10 s: speed {level[:, 2].min():.2f}..{level[:, 2].max():.2f} m/s, altitude "
        f"{level[:, 6].min() - 2500:+.2f}..{level[:, 6].max() - 2500:+.2f} m, psi_c "
        f"{np.degrees(np.ptp(level[:, 4])):.4f} deg band, x after 10 s {level[-1, 5]:.1f} m"
    )

    turn_na = np.r_[np.zeros(10), np.full(300, 4.0), np.full(200, -4.0)]  # 1 s level, 30 s right, 20 s left
    t0 = time.perf_counter()
    r = fly(aircraft, start, turn_na)
    wall = time.perf_counter() - t0
    t, bank = r[:, 0], r[:, 8]
    right = (t > 1.0) & (t <= 31.0)
    rise = t[np.argmax(right & (bank >= 0.95 * target))] - 1.0
    settled = right & (t > 11.0)
    psi = np.unwrap(r[:, 4])
    rate = np.degrees((psi[settled][-1] - psi[settled][0]) / (t[settled][-1] - t[settled][0]))
    print(
        f"step N_a 0 -> 4: bank reaches 95 % of atan(4) = {target:.2f} deg after {rise:.2f} s, peak "
        f"{bank[right].max():.2f} deg ({bank[right].max() - target:+.2f} vs atan(4), "
        f"{bank[right].max() - bank[settled].mean():+.2f} vs the settled {bank[settled].mean():.2f} deg)"
    )
    print(
        f"sustained N_a = 4 (t 11-31 s): heading rate {rate:.2f} deg/s (point mass {math.degrees(9.81 * 4 / 200):.2f}),"
        f" bank {bank[settled].min():.2f}..{bank[settled].max():.2f} deg, load factor "
        f"{r[settled, 9].min():.2f}..{r[settled, 9].max():.2f} g; whole turn: altitude "
        f"{r[right, 6].min() - 2500:+.2f}..{r[right, 6].max() - 2500:+.2f} m, speed "
        f"{r[right, 2].min():.2f}..{r[right, 2].max():.2f} m/s"
    )
    left = t > 31.0
    reach = t[np.argmax(left & (bank <= -0.95 * target))] - 31.0
    print(
        f"reversal N_a +4 -> -4: bank reaches -95 % of atan(4) after {reach:.2f} s, peak {bank[left].min():.2f} deg; "
        f"altitude {r[left, 6].min() - 2500:+.2f}..{r[left, 6].max() - 2500:+.2f} m, speed "
        f"{r[left, 2].min():.2f}..{r[left, 2].max():.2f} m/s"
    )
    print(f"time: {wall:.3f} s wall for this {t[-1]:.1f} s flight ({turn_na.size} decisions, incl. reset)")


if __name__ == "__main__":
    main()

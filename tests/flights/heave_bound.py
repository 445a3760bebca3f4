#!/usr/bin/env python3
"""The least perceived heave (fz) error any cueing algorithm can reach on a
corpus flight, knowing the whole flight in advance: a lower bound, since no
algorithm that runs as the flight comes does better.

    heave_bound.py DT_S FLIGHT.csv [FLIGHT.csv ...]

For each flight and pooled, per case below, prints the perceived fz RMS error
with no heave cue and the least one reachable (m/s^2). The error is scored as
`cueing::scoring` scores it: through the unit-gain Young-Meiry otolith
(13.2 s + 1) / ((5.33 s + 1)(0.66 s + 1)), with 1 g removed, the aircraft's
started at steady state, the platform's at rest at neutral. The platform's fz
is its heave acceleration u (z down) plus, in one case, a tilt's lightening
w = g (1 - cos(tilt)) in [0, g (1 - cos 0.26 rad)], chosen freely and its
surge and sway cost ignored (more than any rig gets). The heave, piecewise
constant acceleration at DT_S, starts at rest and stays within the case's
travel and speed. The convex problem is solved to optimality with Clarabel.

Needs numpy, scipy and cvxpy (`pip install numpy scipy cvxpy`); it is an
analysis script, not part of the build or the tests.
"""
import sys

import cvxpy as cp
import numpy as np
from scipy.signal import cont2discrete, tf2ss

GRAVITY = 9.80665
OTOLITH_NUMERATOR = [13.2, 1.0]
OTOLITH_DENOMINATOR = np.polymul([5.33, 1.0], [0.66, 1.0])

# label, travel down (m), travel up (m), most lightening (m/s^2), speed (m/s)
CASES = [
    ("heave within the envelope's 0.2 m, no tilt", 0.2, 0.2, 0.0, 0.8),
    ("heave over the legs' 0.27 m down / 0.52 m up at neutral, no tilt", 0.27, 0.52, 0.0, 0.8),
    (
        "heave over the legs' travel at any speed, and tilt lightening for free",
        0.27,
        0.52,
        GRAVITY * (1.0 - np.cos(0.26)),
        100.0,
    ),
]


def otolith(dt_s):
    """The unit-gain otolith, exactly discretised for piecewise-constant input."""
    a, b, c, d, _ = cont2discrete(tf2ss(OTOLITH_NUMERATOR, OTOLITH_DENOMINATOR), dt_s, method="zoh")
    return a, b.ravel(), c.ravel(), float(d.ravel()[0])


def fz_from_one_g(path, dt_s):
    """The flight's fz less its 1 g (z down, so positive is lighter), every dt_s."""
    rows = np.loadtxt(path, delimiter=",", comments="#", skiprows=2)
    if rows.shape[1] != 7:
        sys.exit(f"{path}: {rows.shape[1]} columns, expected t,fx,fy,fz,p,q,r")
    grid = np.arange(rows[0, 0], rows[-1, 0], dt_s)
    return np.interp(grid, rows[:, 0], rows[:, 3]) + GRAVITY


def perceived_from_steady_state(signal, dt_s):
    a, b, c, d = otolith(dt_s)
    state = np.linalg.solve(np.eye(2) - a, b * signal[0])
    out = np.empty_like(signal)
    for k, value in enumerate(signal):
        out[k] = c @ state + d * value
        state = a @ state + b * value
    return out


def least_error(aircraft, dt_s, down_m, up_m, lightening_mps2, speed_mps):
    """RMS of the least perceived error, and the largest heave it takes."""
    n = len(aircraft)
    target = perceived_from_steady_state(aircraft, dt_s)
    a, b, c, d = otolith(dt_s)
    acceleration = cp.Variable(n)
    heave = cp.Variable(n + 1)
    speed = cp.Variable(n + 1)
    state = cp.Variable((2, n + 1))
    felt = acceleration
    constraints = [
        heave[0] == 0,
        speed[0] == 0,
        state[:, 0] == 0,
        heave[1:] == heave[:-1] + dt_s * speed[:-1] + 0.5 * dt_s * dt_s * acceleration,
        speed[1:] == speed[:-1] + dt_s * acceleration,
        heave >= -up_m,
        heave <= down_m,
        cp.abs(speed) <= speed_mps,
    ]
    if lightening_mps2 > 0.0:
        lightening = cp.Variable(n)
        felt = acceleration + lightening
        constraints += [lightening >= 0.0, lightening <= lightening_mps2]
    for row in range(2):
        constraints.append(
            state[row, 1:] == a[row, 0] * state[0, :-1] + a[row, 1] * state[1, :-1] + b[row] * felt
        )
    platform = c[0] * state[0, :-1] + c[1] * state[1, :-1] + d * felt
    problem = cp.Problem(cp.Minimize(cp.sum_squares(platform - target)), constraints)
    problem.solve(solver=cp.CLARABEL)
    if problem.status != cp.OPTIMAL:
        sys.exit(f"the solver ended {problem.status}")
    error = platform.value - target
    return np.sqrt(np.mean(target**2)), np.sqrt(np.mean(error**2)), np.max(np.abs(heave.value))


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    dt_s = float(sys.argv[1])
    flights = [(path, fz_from_one_g(path, dt_s)) for path in sys.argv[2:]]
    for label, down_m, up_m, lightening_mps2, speed_mps in CASES:
        print(label)
        samples, none_squared, least_squared = 0, 0.0, 0.0
        for path, aircraft in flights:
            none, least, largest = least_error(aircraft, dt_s, down_m, up_m, lightening_mps2, speed_mps)
            print(f"  {path}: no cue {none:.3f}, least {least:.3f} m/s^2 (heave to {largest:.3f} m)")
            samples += len(aircraft)
            none_squared += len(aircraft) * none**2
            least_squared += len(aircraft) * least**2
        print(f"  pooled: no cue {np.sqrt(none_squared / samples):.3f}, least {np.sqrt(least_squared / samples):.3f} m/s^2")


if __name__ == "__main__":
    main()

"""The dense check catches every limit: one plan per limit of Eq. (6) that breaks it alone.

Each plan is one short constant-acceleration arc p(t) = p0 + u0 t + w t^2 / 2 (a quadratic
Bezier curve, exact) of the default vehicle (Table 2), chosen so that exactly one limit is
broken; verify() must report that constraint with a negative margin, by the amount a
closed form or the independent inversion of test/reference.py gives, and every
other constraint met.
"""
import math
from dataclasses import dataclass

import numpy as np
import pytest

from bcbs_ros.core import BoundaryState, Problem, UavSpec, Vehicle
from bcbs_ros.core.verify import CONSTRAINT_NAMES, DEFAULT_SAMPLES, verify

from reference import flight, limit_margins

VEH = Vehicle()
START = np.array([0.0, 0.0, 3000.0])


def _direction(gamma_deg):
    g = math.radians(gamma_deg)
    return np.array([math.cos(g), 0.0, math.sin(g)])


@dataclass(frozen=True)
class Breach:
    """A plan that breaks ``limit`` only: initial velocity u0 (m/s), constant acceleration
    w (m/s^2), duration T (s); ``margin`` the closed-form worst margin, or None where only
    the independent inversion gives it."""

    limit: str
    u0: tuple
    w: tuple
    T: float
    margin: float | None

    def control_points(self):
        u0, w, T = np.array(self.u0), np.array(self.w), self.T
        return np.array([START, START + u0 * T / 2, START + u0 * T + w * T**2 / 2])


BREACHES = [
    # 17 m/s straight and level: 1 m/s under v_min all along.
    Breach("speed_min", (17.0, 0.0, 0.0), (0.0, 0.0, 0.0), 100.0, 17.0 - VEH.v_min_mps),
    # A 35 deg climb braking from 31 to 19 m/s: the braking pays for the climb's thrust.
    Breach("gamma_max", tuple(31.0 * _direction(35.0)), tuple(-4.0 * _direction(35.0)), 3.0,
           VEH.gamma_max_rad - math.radians(35.0)),
    # A 25 deg dive speeding up from 19 to 31 m/s: the speeding up keeps the thrust >= 0.
    Breach("gamma_min", tuple(19.0 * _direction(-25.0)), tuple(4.0 * _direction(-25.0)), 3.0,
           math.radians(-25.0) - VEH.gamma_min_rad),
    # A pull-up at 11 m/s^2 from level flight at 28 m/s: |a| = 11 all along.
    Breach("accel_max", (28.0, 0.0, 0.0), (0.0, 0.0, 11.0), 0.3, VEH.a_max_mps2 - 11.0),
    # A pull-up at 8 m/s^2 at 19.5 m/s: more lift than 10 deg of alpha gives that slowly.
    Breach("alpha_max", (19.5, 0.0, 0.0), (0.0, 0.0, 8.0), 0.2, None),
    # A level turn entered at 25 m/s with 5.2 m/s^2 sideways: roll atan(5.2 / g) at t = 0,
    # where the sideways acceleration is all normal to the track.
    Breach("roll_max", (25.0, 0.0, 0.0), (0.0, 5.2, 0.0), 0.5,
           VEH.phi_max_rad - math.atan(5.2 / VEH.gravity_mps2)),
    # Braking at 5 m/s^2 in level flight from 30 to 20 m/s: more than the drag can do.
    Breach("thrust_min", (30.0, 0.0, 0.0), (-5.0, 0.0, 0.0), 2.0, None),
]


def _one_uav_problem(breach: Breach) -> Problem:
    # verify() judges the curve; the boundary states (level, at the curve's end speeds,
    # inside the envelope as a UavSpec requires) only carry the vehicle and the id.
    P = breach.control_points()
    speeds = np.linalg.norm([breach.u0, np.add(breach.u0, np.multiply(breach.w, breach.T))], axis=1)
    start = BoundaryState(tuple(P[0]), float(np.clip(speeds[0], VEH.v_min_mps, VEH.v_max_mps)), 0.0, 0.0)
    goal = BoundaryState(tuple(P[-1]), float(np.clip(speeds[1], VEH.v_min_mps, VEH.v_max_mps)), 0.0, 0.0)
    return Problem((UavSpec("u", start, goal, vehicle=VEH, degree=6),))


@pytest.mark.parametrize("breach", BREACHES, ids=[b.limit for b in BREACHES])
def test_verify_reports_the_one_limit_a_plan_breaks_by_its_amount(breach):
    problem = _one_uav_problem(breach)
    P = breach.control_points()
    report = verify(problem, breach.T, [P])
    assert not report.ok
    checks = {c.name: c for c in report.constraints}
    broken = checks[breach.limit]
    assert broken.margin < 0 and report.max_violation[breach.limit] == pytest.approx(-broken.margin)
    # The amount: independently inverted on verify's own grid, and the closed form.
    reference = limit_margins(flight(P, breach.T, np.linspace(0.0, 1.0, DEFAULT_SAMPLES), VEH), VEH)
    assert broken.margin == pytest.approx(reference[breach.limit].min(), rel=1e-9, abs=1e-12)
    if breach.margin is not None:
        assert broken.margin == pytest.approx(breach.margin, rel=1e-9, abs=1e-12)
    # Only that limit: every other one is met, here and in the independent inversion.
    for name in CONSTRAINT_NAMES:
        if name != breach.limit:
            assert checks[name].margin > 0, (name, checks[name].margin)
            assert reference[name].min() > 0, name

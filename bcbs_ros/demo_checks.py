"""The demo's own checks of a flown mission, and its one-line verdict. No rclpy.

:func:`judge` reads the demo's summary (the dict written to ``demo_summary.json``) and
returns a :class:`Verdict`: PASS (exit 0) when every check holds, FAIL (exit 1) naming
each failed check with its measured value and its limit. :func:`stopped` is the verdict
of a flight that did not run to its end (a node died, a wait timed out, trigger 1 was
refused, Ctrl-C).

The checks:

- **triggers**: both triggers were answered OK by the planner and a plan was received
  for each (summary key ``triggers``).
- **separation**: the smallest distance between two UAVs measured from odometry
  (``min_separation_m``) is at least E_d (``separation_required_m``) minus
  :data:`TRACKING_ALLOWANCE_M`.
- **arrival, per UAV**: the closest approach of the UAV's odometry (the polyline through
  its samples) to its goal in the final plan is within :data:`GOAL_RADIUS_M` of that goal
  (``arrival_miss_m``), at a time within :data:`ARRIVAL_WINDOW_S` of the final plan's
  t0 + T (``arrival_time_s`` against ``arrival_due_s``, s of sim time). The approach is
  searched from the final plan's epoch to 5 s after its end, so the loiter circle that
  follows cannot pass the goal again inside the window.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Odometry may come closer than the certified E_d by this much, m. The plans are
#: certified at E_d; each UAV flies its curve within its tracking error, so two UAVs can
#: close by twice that. The followers' setpoints at their rate, extrapolated by the sims,
#: keep each UAV within a few metres of its curve also just after a replan's acceleration
#: jump (the closed-loop test bounds it by 5 m): twice 5 m, the margin the fault tests
#: allow as well.
TRACKING_ALLOWANCE_M = 10.0
#: Largest distance from its goal at the closest approach, m.
GOAL_RADIUS_M = 10.0
#: Largest |closest-approach time - (t0 + T)| of the final plan, s of sim time.
ARRIVAL_WINDOW_S = 1.0
#: Triggers the demo sends: the Table 1 mission points, then the goal swap.
N_TRIGGERS = 2


@dataclass(frozen=True)
class Check:
    """One check. ``measured`` and ``limit`` are short texts with units (the figures as
    the summary line shows them); ``passed`` is False also for a missing or NaN figure."""

    name: str
    passed: bool
    measured: str
    limit: str

    def as_json(self) -> dict:
        return {"name": self.name, "passed": self.passed, "measured": self.measured, "limit": self.limit}


@dataclass(frozen=True)
class Verdict:
    """The checks of one flight and their outcome.

    ``checks``: empty when the flight stopped early; ``stopped``: the reason it did not
    run to its end, else empty; ``note``: the short figures the PASS line shows.
    """

    checks: tuple
    stopped: str = ""
    note: str = ""

    @property
    def passed(self) -> bool:
        return not self.stopped and bool(self.checks) and all(c.passed for c in self.checks)

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1

    @property
    def line(self) -> str:
        """``verdict: PASS (<note>)`` or ``verdict: FAIL: <reason or failed checks>``, one line."""
        if self.passed:
            return f"verdict: PASS ({self.note})"
        failed = [self.stopped] if self.stopped else []
        failed += [f"{c.name} {c.measured}, limit {c.limit}" for c in self.checks if not c.passed]
        return "verdict: FAIL: " + "; ".join(failed or ["no checks ran"])

    def as_json(self) -> dict:
        """The summary's ``checks`` and ``verdict`` keys."""
        return {"checks": [c.as_json() for c in self.checks], "verdict": self.line}


def _number(value) -> float:
    """A figure of the summary as a float; NaN when missing or not a number (so it fails)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def check_triggers(summary: dict) -> Check:
    """Both triggers answered OK and a plan received for each (key ``triggers``: a list
    of ``{"seq", "answered_ok", "plan_received", "answer"}``)."""
    triggers = summary.get("triggers") or []
    good = [t for t in triggers if t.get("answered_ok") and t.get("plan_received")]
    bad = [f"trigger {t.get('seq')}: " + ("no plan received" if t.get("answered_ok") else t.get("answer") or "no answer")
           for t in triggers if t not in good]
    measured = f"{len(good)} of {N_TRIGGERS} answered OK with a plan" + "".join(f"; {b}" for b in bad)
    return Check("triggers", len(good) == len(triggers) == N_TRIGGERS, measured,
                 f"{N_TRIGGERS} of {N_TRIGGERS}")


def check_separation(summary: dict) -> Check:
    """Minimum separation from odometry >= E_d - :data:`TRACKING_ALLOWANCE_M`."""
    sep, e_d = _number(summary.get("min_separation_m")), _number(summary.get("separation_required_m"))
    floor = e_d - TRACKING_ALLOWANCE_M
    return Check("separation", sep >= floor, f"{sep:.1f} m",
                 f">= {floor:g} m (E_d {e_d:g} m - tracking allowance {TRACKING_ALLOWANCE_M:g} m)")


def check_arrivals(summary: dict) -> list:
    """One check per UAV of ``arrival_miss_m``: closest approach within
    :data:`GOAL_RADIUS_M` of its goal, at a time within :data:`ARRIVAL_WINDOW_S` of
    ``arrival_due_s``. A single failed check when no UAV was measured."""
    due = _number(summary.get("arrival_due_s"))
    times = summary.get("arrival_time_s") or {}
    checks = []
    for uid, miss in (summary.get("arrival_miss_m") or {}).items():
        miss, off = _number(miss), abs(_number(times.get(uid)) - due)
        checks.append(Check(f"arrival {uid}", miss <= GOAL_RADIUS_M and off <= ARRIVAL_WINDOW_S,
                            f"{miss:.2f} m from its goal, {off:.3f} s off t0 + T",
                            f"<= {GOAL_RADIUS_M:g} m, <= {ARRIVAL_WINDOW_S:g} s"))
    return checks or [Check("arrivals", False, "no UAV measured", "every UAV")]


def judge(summary: dict) -> Verdict:
    """The verdict of a flight that ran to its end, from its summary dict."""
    triggers, separation, arrivals = check_triggers(summary), check_separation(summary), check_arrivals(summary)
    misses = [_number(v) for v in (summary.get("arrival_miss_m") or {}).values()]
    offs = [abs(_number(v) - _number(summary.get("arrival_due_s")))
            for v in (summary.get("arrival_time_s") or {}).values()]
    note = (f"{N_TRIGGERS} triggers planned; separation {separation.measured} >= "
            f"{_number(summary.get('separation_required_m')) - TRACKING_ALLOWANCE_M:g} m; "
            f"every UAV within {max(misses, default=math.nan):.2f} m of its goal, "
            f"{max(offs, default=math.nan):.3f} s of t0 + T")
    return Verdict((triggers, separation, *arrivals), note=note)


def stopped(reason: str) -> Verdict:
    """The verdict of a flight that did not run to its end: FAIL with ``reason``."""
    return Verdict((), stopped=reason)

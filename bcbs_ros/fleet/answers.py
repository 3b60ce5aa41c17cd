"""What the planner says on ``/diagnostics`` (status ``bcbs_planner``): levels, texts, keys.

Every answer to a trigger carries ``event``, ``trigger`` (the planner's count of triggers,
from 1; empty for a rejoin, whose answers carry ``rejoin_of``), ``trigger_stamp``,
``solve_time_ms``, ``T_s``, ``certified_min_separation_m``, ``iterations`` and
``plan_stamp`` (epoch of the newest plan, s), and what the event adds. The texts and keys
are the public contract (``docs/planner.md``); the node only publishes them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core.plan import NS_PER_S
from ..core.wind import wind_vector
from .acceptance import stamp_text
from .arrival import ARRIVAL_FIELD, ahead_s

#: Levels of diagnostic_msgs/DiagnosticStatus (its OK, WARN and ERROR bytes, as ints).
OK, WARN, ERROR = 0, 1, 2


@dataclass(frozen=True)
class Answer:
    """One status to publish: ``level`` (OK/WARN/ERROR), ``event``, ``message``, and the
    key-values ``values`` (``seq`` becomes ``trigger``; the defaults fill the rest)."""

    level: int
    event: str
    message: str
    values: dict = field(default_factory=dict)


def answer_values(event: str, seq, trigger_stamp: str, newest_stamp_ns, values: dict) -> dict:
    """The key-values of an answer: the common keys, then ``values``."""
    kv = {"event": event, "trigger": "" if seq is None else seq, "trigger_stamp": trigger_stamp,
          "solve_time_ms": "", "T_s": "", "certified_min_separation_m": "", "iterations": "",
          "plan_stamp": stamp_text(newest_stamp_ns)}
    kv.update(values)
    return kv


def trigger_refused(seq: int, tag: str, reason: str, scope: str = "") -> Answer:
    """ERROR ``trigger_refused`` in the executor: the trigger itself is not acceptable
    (``scope``: the planner's ``replan_scope``)."""
    return Answer(ERROR, "trigger_refused", f"trigger {seq} refused: {reason}; plan in force kept",
                  dict(seq=seq, trigger_stamp=tag, scope=scope))


def refused(req, reason: str) -> Answer:
    """ERROR ``trigger_refused``: the request cannot be planned, for ``reason``."""
    return Answer(ERROR, "trigger_refused", f"{req.label} refused: {reason}; plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, scope=req.values.get("replan_scope", "fleet")))


def superseded(replaced, seq: int) -> Answer:
    return Answer(WARN, "superseded", f"{replaced.label} superseded by trigger {seq} before its solve "
                                      "started (the latest trigger wins)",
                  dict(trigger_stamp=replaced.tag, **replaced.answers))


def request_scope(fleet, trigger, sources, problem, warm) -> dict:
    """Key-values naming the UAVs of a request and where their starts came from."""
    return dict(uav_ids=",".join(fleet.goals), named=",".join(trigger.uav_ids), kept_goals=",".join(fleet.kept),
                left_out=",".join(fleet.left_out), start_states="; ".join(sources),
                committed=",".join(c.uav_id for c in problem.committed),
                warm_start="" if warm is None else ",".join(
                    u.id for u, row in zip(problem.uavs, warm.rows) if row is not None),
                wind_mps=wind_text(problem.wind_mps))


def wind_text(wind_mps) -> str:
    """A wind (3,) m/s as the text of the ``wind_mps`` keys: ``wx,wy,wz``, 3 decimals."""
    return ",".join(f"{float(w):.3f}" for w in wind_mps)


def wind_refused(reason: str, in_force) -> Answer:
    """ERROR ``wind_refused``: a ``/fleet/wind`` estimate refused; ``in_force`` (3,) m/s stays."""
    return Answer(ERROR, "wind_refused", f"wind estimate refused: {reason}; the wind in force "
                                         f"({wind_text(in_force)}) m/s and the plan in force kept",
                  {"wind_mps": wind_text(in_force)})


def solve_values(result, scope: dict) -> dict:
    """Key-values of a finished solve (times ms and s, the certificate m) and ``scope``."""
    cert = certificate_m(result)
    return dict(solve_time_ms=f"{result.solve_time_s * 1e3:.1f}", T_s=f"{result.T_s:.3f}",
                certified_min_separation_m=f"{cert:.1f}", iterations=result.iterations,
                optimizer=result.stats.optimizer, **zone_values(result), **scope)


def zone_values(result) -> dict:
    """``min_zone_clearance_m``: the certified lower bound of the smallest horizontal
    distance of any curve to any no-fly zone's surface in its band, m (``inf``: no curve in
    any band; negative: not proven clear); no key for a solve without zones."""
    zones = result.report.zones if result.report is not None else ()
    if not zones:
        return {}
    return {"min_zone_clearance_m": f"{min(z.clearance_lower_bound_m for z in zones):.1f}"}


def certificate_m(result) -> float:
    """Certified lower bound of the pairwise distance, m (nan without a report)."""
    return result.report.separation.min_lower_bound_m if result.report is not None else math.nan


def solve_failed(req, result, stats: dict) -> Answer:
    return Answer(ERROR, "solve_failed", f"{req.label}: no certified-safe plan ({result.status.value}): "
                                         f"{result.message}; plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, cause=result.status.value, **stats))


def solver_died(req, exc) -> Answer:
    """ERROR ``solve_failed``, ``cause`` ``solver_process_died``: the solver's child process
    ended during the solve (``exc``, a SolverProcessDied, says how); a new one was started."""
    return Answer(ERROR, "solve_failed", f"{req.label}: no certified-safe plan (solver_process_died): {exc}; "
                                         "plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, cause="solver_process_died",
                       scope=req.values.get("replan_scope", "fleet")))


def _arrival_window(req, ends) -> tuple:
    """(words, key-values) of the feasible range ``ends`` ((T_min, T_max) s after the
    request's epoch, nan: not found): ``field``, ``feasible_range_s`` ("T_min,T_max", s),
    ``earliest_arrival`` and ``latest_arrival`` (ROS times, s; empty when not found)."""
    arrival = [stamp_text(req.t0_ns + int(round(T * NS_PER_S))) if math.isfinite(T) else "" for T in ends]
    words = ", ".join(f"{name} {a} s" for name, a in zip(("earliest", "latest"), arrival) if a) or "none found"
    return words, dict(field=ARRIVAL_FIELD,
                       feasible_range_s=",".join("" if not math.isfinite(T) else f"{T:.3f}" for T in ends),
                       earliest_arrival=arrival[0], latest_arrival=arrival[1])


def arrival_refused(req, result, stats: dict) -> Answer:
    """ERROR ``trigger_refused``: no plan at the trigger's arrival time, which lies outside
    the feasible range the solve found (``result.feasible_range_s``, s after the epoch).
    Keys: ``cause`` (``arrival_time_infeasible``), those of :func:`_arrival_window`, and
    the solve's, ``arrival_time_s`` among them."""
    words, window = _arrival_window(req, result.feasible_range_s)
    return Answer(ERROR, "trigger_refused",
                  f"{req.label} refused: {ARRIVAL_FIELD} = {ahead_s(req.trigger):g} s: {result.message} "
                  f"(arrival {words}); plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, **stats, cause=result.status.value, **window))


def arrival_passed(req, reason: str, ends) -> Answer:
    """ERROR ``trigger_refused``: the trigger's arrival time is at or before the epoch
    (``reason`` says by how much); with the feasible range ``ends`` (s after the epoch)
    found from the request's starts. Keys: ``cause`` (``arrival_time_passed``) and those
    of :func:`_arrival_window`."""
    words, window = _arrival_window(req, ends)
    return Answer(ERROR, "trigger_refused", f"{req.label} refused: {reason} (arrival {words}); plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, cause="arrival_time_passed", **window))


def late(req, late_s: float, stats: dict) -> Answer:
    return Answer(ERROR, "late", f"{req.label}: the solve finished {late_s:.3f} s after the plan epoch; raise "
                                 f"start_delay_s ({req.values['start_delay_s']:g} s); plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers, **stats))


def published(req, result, plan, fleet, stats: dict, file_note: str) -> Answer:
    """``plan_published``: OK, WARN for an anytime plan, ERROR when the state file was not
    written (``file_note`` says so)."""
    kept = f"; goals kept for {', '.join(fleet.kept)}" if fleet.kept else ""
    if stats.get("committed"):
        kept += f"; certified against the plans in force of {stats['committed'].replace(',', ', ')}"
    left = f"; left out (no plan, no fresh odometry): {', '.join(fleet.left_out)}" if fleet.left_out else ""
    level = ERROR if file_note else OK
    anytime = ""
    degree = result.stats.anytime_degree
    if degree is not None:
        stats = dict(stats, anytime_degree=degree)
        anytime = (f"; solve_budget_s ran out: the verified degree-{degree} plan of the warm-start chain "
                   f"(degree {req.values['degree']} not reached)")
        level = max(level, WARN)
    return Answer(level, "plan_published",
                  f"{req.label}: plan published, T = {result.T_s:.3f} s, epoch {plan.epoch_s:.3f} s, "
                  f"solved in {result.solve_time_s * 1e3:.1f} ms, {len(plan.uav_ids)} UAVs certified pairwise"
                  f"{kept}{left}{anytime}{file_note}", dict(trigger_stamp=req.tag, **req.answers, **stats))


def refused_by_follower(uid: str, plan, reason: str, newest, stays: str, then: str) -> Answer:
    """A follower refused ``plan``: WARN if a newer plan is out, ERROR (the fleet is split)
    if it is the newest; ``stays`` is what the UAV flies instead, ``then`` what follows."""
    keys = dict(refused_by=uid, refused_plan_stamp=stamp_text(plan.stamp_ns))
    if plan is not newest:
        return Answer(WARN, "plan_refused_by_follower",
                      f"{uid} refused the plan with epoch {plan.epoch_s:.3f} s ({reason}); a newer plan "
                      "has been published since", keys)
    return Answer(ERROR, "plan_refused_by_follower",
                  f"{uid} refused the newest plan (epoch {plan.epoch_s:.3f} s): {reason}. It stays on {stays}, "
                  f"so the fleet no longer flies one plan certified as a whole; {then}", keys)


def heartbeat(*, seq: int, loading: bool, busy: bool, odometry, max_age_s: float, newest, source: str,
              refused_by, repeats: int, state_file: bool, state_problem: str, wind_mps=None,
              wind_warn_mps: float = math.inf) -> Answer:
    """The heartbeat (event ``heartbeat``): WARN while odometry is stale or missing, the
    state file has a problem, the newest plan was refused, or the wind estimate differs
    from the newest plan's wind by more than ``wind_warn_mps``; OK otherwise.

    ``odometry``: a :class:`bcbs_ros.fleet.freshness.OdometryReport`; ``newest``: the
    newest stored plan or None; ``source``: where it came from; ``refused_by``: ids that
    refused it; ``repeats``: its re-publications; ``state_file``: whether one is used;
    ``wind_mps``: the estimate in force (3,) m/s (None: still air).
    """
    level, text = OK, "loading the solver" if loading else "solving" if busy else "idle"
    if odometry.stale:
        level = WARN
        text += f"; odometry older than max_odom_age_s = {max_age_s:g} s or missing: {', '.join(odometry.stale)}"
    if state_problem:
        level = WARN
        text += f"; state file {state_problem}"
    if refused_by:
        level = WARN
        text += f"; the newest plan was refused by {', '.join(refused_by)}: the fleet flies more than one plan"
    plan = None if newest is None else newest.plan
    wind = wind_vector(wind_mps)
    change = None if plan is None else math.dist(wind, plan.wind_mps)
    if change is not None and change > wind_warn_mps:
        level = WARN
        text += (f"; the wind estimate ({wind_text(wind)}) m/s differs from the plan in force's wind "
                 f"({wind_text(plan.wind_mps)}) m/s by {change:.2f} m/s (> wind_warn_mps = {wind_warn_mps:g}): "
                 "its certificate is for other air; a trigger replans with the estimate")
    return Answer(level, "heartbeat", text, {
        "event": "heartbeat", "trigger": seq, "fresh_odometry": ",".join(odometry.fresh),
        "stale_odometry": ", ".join(odometry.stale), "busy": str(busy).lower(),
        "plan_stamp": "" if plan is None else stamp_text(plan.stamp_ns),
        "T_s": "" if plan is None else f"{plan.duration_s:.3f}",
        "certified_min_separation_m": "" if newest is None else f"{newest.certified_min_separation_m:.1f}",
        "plan_source": source, "refused_by": ",".join(refused_by), "plan_repeats": repeats,
        "state_file": "" if not state_file else (state_problem or "ok"),
        "wind_mps": wind_text(wind), "plan_wind_mps": "" if plan is None else wind_text(plan.wind_mps),
        "wind_change_mps": "" if change is None else f"{change:.3f}"})


def internal_error(req, exc: BaseException) -> Answer:
    return Answer(ERROR, "internal_error", f"{req.label}: internal error {exc!r}; plan in force kept",
                  dict(trigger_stamp=req.tag, **req.answers))


def rejoin_impossible(seq: int, exc: BaseException) -> Answer:
    return Answer(ERROR, "rejoin_refused", f"rejoin after trigger {seq} impossible: {exc}", dict(rejoin_of=seq))


def rejoin_abandoned(req, attempts: int) -> Answer:
    return Answer(ERROR, "rejoin_abandoned", f"{req.label}: no rejoin plan after {attempts} attempts; the fleet "
                                             "still flies more than one plan: send a trigger", dict(rejoin_of=req.seq))


def recovered(path: str, stored) -> Answer:
    """``plan_recovered``: the newest plan of the state file, re-published unchanged."""
    plan = stored.plan
    return Answer(OK, "plan_recovered",
                  f"plan recovered from {path} without solving: epoch {plan.epoch_s:.3f} s, "
                  f"T = {plan.duration_s:.3f} s, {len(plan.uav_ids)} UAVs; re-published unchanged",
                  {"T_s": f"{plan.duration_s:.3f}", "plan_source": "recovered", "uav_ids": ",".join(plan.uav_ids),
                   "certified_min_separation_m": f"{stored.certified_min_separation_m:.1f}"})

"""The planner's state file: the plans in force, kept on disk so a restart knows them.

Why a file and not recovery from the followers: a ``/fleet/plan`` sample is
transient-local, so it dies with its only writer, the planner. Each follower does hold
the whole fleet plan, but asking them would need a new service or topic in the public
contract, at least one follower reachable over the radio at the moment of the restart,
and a rule for followers that disagree (one refused a plan, one restarted and holds
nothing). The file is local to the planner, needs no link, and holds exactly what it
published, byte for byte: a restarted planner re-publishes the same message (same stamp),
which every follower flying it recognises and ignores.

What is stored (JSON, ``"format": "bcbs_ros planner state"``, ``"version": 1``): the newest
plans published (oldest first, epochs strictly increasing; the newest is the plan in
force or about to be), each with its epoch ``stamp_ns`` (ROS time, integer ns), ``uav_ids``,
``duration_s`` (T, s), ``control_points`` (N, n+1, 3) in m (ENU ``map``), ``wind_mps`` (3,)
m/s, the wind it was planned for (absent in older files: still air), and the
``certified_min_separation_m`` (m) its certificate gave (``null`` when unknown, and for a
one-UAV plan, whose bound is +inf: no pair; read back as nan or +inf). Floats are written with
``repr`` precision, so they read back bit for bit and the re-published message is
identical. ``written_unix_s`` (wall time of the write, s) is informational.

How it is written (:func:`save_plans`): a temporary file in the same directory, flushed
and ``fsync``-ed, then ``os.replace`` over the old file and the directory ``fsync``-ed. A
crash at any instant leaves either the old file or the new one, never a torn one.

The file belongs to one mission: a planner started with a file from an earlier mission
recovers that mission's plan. Give each mission its own path (or delete the file).
"""
from __future__ import annotations

import json
import math
import os
import tempfile
import time
from dataclasses import dataclass

from ..core.errors import InvalidInputError
from ..core.plan import FleetPlan

FORMAT = "bcbs_ros planner state"
VERSION = 1
#: Largest state file read, bytes. A case-1 plan takes about 3 kB; 256 UAVs at degree
#: 40 with a few plans of history stay far below this, and a runaway file is refused
#: before it is parsed.
MAX_STATE_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class StoredPlan:
    """One published plan and what its certificate said.

    Attributes
    ----------
    plan : the :class:`bcbs_ros.core.plan.FleetPlan` as published.
    certified_min_separation_m : certified lower bound of the pairwise distance, m
        (nan when unknown, +inf for a one-UAV plan: no pair to separate).
    """

    plan: FleetPlan
    certified_min_separation_m: float = math.nan


def _plan_to_dict(item: StoredPlan) -> dict:
    p = item.plan
    return {"stamp_ns": p.stamp_ns, "uav_ids": list(p.uav_ids), "duration_s": p.duration_s,
            "control_points": p.control_points.tolist(), "wind_mps": [float(w) for w in p.wind_mps],
            # JSON has no inf: a one-UAV plan's bound (+inf) is null like an unknown one, and
            # load_plans tells them apart by the number of UAVs.
            "certified_min_separation_m": float(item.certified_min_separation_m)
            if math.isfinite(item.certified_min_separation_m) else None}


def save_plans(path, plans) -> None:
    """Write ``plans`` (sequence of :class:`StoredPlan`, oldest first) to ``path`` atomically.

    Raises OSError when the directory is not writable or the disk is full; the old file
    is then left as it was.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    text = json.dumps({"format": FORMAT, "version": VERSION, "written_unix_s": time.time(),
                       "plans": [_plan_to_dict(p) for p in plans]}, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    # The rename itself is durable only once the directory entry is on disk.
    dir_fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def load_plans(path) -> list:
    """The :class:`StoredPlan` list of a state file, oldest first; ``[]`` if it does not exist.

    Raises
    ------
    InvalidInputError naming the file and the field when the file is unreadable, too
    large, not this format or version, or holds a plan :class:`FleetPlan` refuses, or
    epochs that do not increase.
    """
    path = os.fspath(path)
    try:
        size = os.path.getsize(path)
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise InvalidInputError("state_file", path, f"cannot be read: {exc}") from None
    if size > MAX_STATE_BYTES:
        raise InvalidInputError("state_file", path, f"{size} bytes, more than {MAX_STATE_BYTES}")
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InvalidInputError("state_file", path, f"is not readable JSON: {exc}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InvalidInputError(f"{path}: format", data.get("format") if isinstance(data, dict) else data,
                                f"must be {FORMAT!r}")
    if data.get("version") != VERSION:
        raise InvalidInputError(f"{path}: version", data.get("version"), f"must be {VERSION}")
    items = data.get("plans")
    if not isinstance(items, list):
        raise InvalidInputError(f"{path}: plans", type(items).__name__, "must be a list")
    out = []
    for k, item in enumerate(items):
        where = f"{path}: plans[{k}]"
        if not isinstance(item, dict):
            raise InvalidInputError(where, type(item).__name__, "must be a mapping")
        try:
            plan = FleetPlan(item.get("stamp_ns"), tuple(item.get("uav_ids") or ()),
                             item.get("control_points"), item.get("duration_s"),
                             wind_mps=item.get("wind_mps", (0.0, 0.0, 0.0)))  # a file from before wind: still air
        except InvalidInputError as exc:
            raise InvalidInputError(f"{where}.{exc.field}", exc.value, exc.reason) from None
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(where, "...", f"malformed plan: {exc}") from None
        cert = item.get("certified_min_separation_m")
        if cert is None:
            cert = math.inf if len(plan.uav_ids) == 1 else math.nan
        elif isinstance(cert, bool) or not isinstance(cert, (int, float)) or not math.isfinite(cert):
            raise InvalidInputError(f"{where}.certified_min_separation_m", cert, "must be a finite number or null")
        if out and plan.stamp_ns <= out[-1].plan.stamp_ns:
            raise InvalidInputError(f"{where}.stamp_ns", plan.stamp_ns,
                                    f"must be after the previous plan's ({out[-1].plan.stamp_ns})")
        out.append(StoredPlan(plan, float(cert)))
    return out


def load_fleet_plans(path, uav_ids) -> list:
    """:func:`load_plans`, refusing a file whose plans name a UAV outside ``uav_ids`` (a file
    of another fleet or mission) with InvalidInputError."""
    stored = load_plans(path)
    for item in stored:
        foreign = [u for u in item.plan.uav_ids if u not in uav_ids]
        if foreign:
            raise InvalidInputError(f"{path}: uav_ids", foreign,
                                    f"not in this planner's uav_ids {list(uav_ids)}: a file of another fleet or mission")
    return stored

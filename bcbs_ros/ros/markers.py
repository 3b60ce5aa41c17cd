"""``/fleet/plan_markers`` (visualization_msgs/MarkerArray): the plans in force, for RViz.

Every array is the whole picture: each UAV from the plan it flies (after named replans,
plans of different epochs, :func:`in_force_markers`), in layers:

1. one ``DELETEALL`` marker, so that what an earlier plan drew (a UAV it had and this
   one has not, a longer curve) is gone before the new markers are added;
2. namespace ``bcbs_plan``: one LINE_STRIP per UAV along its Bezier curve (id = index of
   the UAV in the planner's ``uav_ids``, in :func:`plan_markers` in the plan; ``text`` =
   its id);
3. namespace ``bcbs_loiter``: one closed LINE_STRIP per UAV along the level hold circle
   it flies after T (:func:`bcbs_ros.core.loiter.loiter_circle`), for the planner's
   vehicle.

4. namespace ``bcbs_no_fly``: one translucent CYLINDER per no-fly zone the plan was
   solved against (id = index of the zone), from z_min to z_max; an open bound is drawn
   ``ZONE_DRAW_MARGIN_M`` beyond the plan's altitudes.

A further layer is a builder that returns its markers in a namespace of its own, passed
to :func:`fleet_markers`: the DELETEALL at the head then clears it with the rest, and
:func:`fleet_markers` refuses a layer whose (namespace, id) pairs collide with another's.

Points are absolute (identity pose; a zone's cylinder is posed at its centre), m, ENU,
in ``frame_id``. Markers never expire
(lifetime 0): the next array's DELETEALL replaces them. RViz, not the planner, is the
reader this layout is made for; any MarkerArray reader gets the same geometry.
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ..core.bernstein import evaluate
from ..core.errors import InvalidInputError
from ..core.loiter import LoiterCircle
from ..core.plan import FleetPlan
from ..core.vehicle import Vehicle

#: Namespaces of the layers (RViz lists each, with a check box, under the display).
PLAN_NAMESPACE = "bcbs_plan"
LOITER_NAMESPACE = "bcbs_loiter"
ZONE_NAMESPACE = "bcbs_no_fly"
#: How far beyond the plan's lowest and highest points an open zone bound is drawn, m.
ZONE_DRAW_MARGIN_M = 500.0
#: Colour of the zones (RGBA): translucent red, so the curves inside stay visible.
ZONE_COLOR = (0.85, 0.0, 0.0, 0.3)
#: Points per curve and per circle (the circle's last point closes it on its first).
CURVE_SAMPLES = 60
CIRCLE_SAMPLES = 73
#: Line widths, m: wide enough to see on a map of kilometres.
CURVE_WIDTH_M = 20.0
CIRCLE_WIDTH_M = 10.0
#: Opacity of the hold circles, drawn fainter than the curves they follow.
CIRCLE_ALPHA = 0.5
#: Period of the planner's re-publication of the newest array, s of steady time. RViz's
#: MarkerArray display subscribes volatile by default and so never gets the latched
#: sample; a second is as long as a user waits after adding the display.
REPUBLISH_PERIOD_S = 1.0
#: One colour per UAV (RGB), by index in the plan, cycled.
PALETTE = ((0.89, 0.10, 0.11), (0.22, 0.49, 0.72), (0.30, 0.69, 0.29),
           (0.60, 0.31, 0.64), (1.00, 0.50, 0.00), (0.65, 0.34, 0.16))

# The stamp of every marker stays zero (a new Marker's). RViz2 transforms a marker once,
# on arrival, at its header stamp (rviz_default_plugins MarkerBase::transform) and shows
# nothing when that lookup fails: the plan epoch lies in the future (an extrapolation
# error whenever the fixed frame is not frame_id), and the planner's "now" need not be on
# RViz's clock (use_sim_time on one side only). A zero stamp asks tf2 for the latest
# transform, which is right for geometry fixed in the world frame. frame_locked stays
# False: the world frame does not move, so nothing needs re-transforming at every frame.


def _marker(frame_id: str, ns: str, marker_id: int, marker_type: int) -> Marker:
    m = Marker()
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = int(marker_id)
    m.type = marker_type
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    return m


def _points(xyz) -> list:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in np.asarray(xyz, dtype=float)]


def _color(k: int, alpha: float) -> ColorRGBA:
    r, g, b = PALETTE[k % len(PALETTE)]
    return ColorRGBA(r=r, g=g, b=b, a=float(alpha))


def delete_all(frame_id: str = "map") -> Marker:
    """The DELETEALL marker heading every array. Its namespace is empty: RViz2 then
    clears every marker of the display (a non-empty one would clear that namespace
    only, in the RViz2 versions that read it, and everything in older ones)."""
    m = _marker(frame_id, "", 0, Marker.LINE_STRIP)
    m.action = Marker.DELETEALL
    return m


def curve_markers(plan: FleetPlan, *, frame_id: str = "map", samples: int = CURVE_SAMPLES,
                  line_width_m: float = CURVE_WIDTH_M, index_of=None) -> list:
    """One LINE_STRIP per UAV of ``plan``: its curve at ``samples`` evenly spaced tau in
    [0, 1] (namespace PLAN_NAMESPACE, id and colour = ``index_of[uid]``, by default the
    index in the plan; ``text`` = UAV id)."""
    tau = np.linspace(0.0, 1.0, int(samples))
    out = []
    for k, uid in enumerate(plan.uav_ids):
        i = k if index_of is None else index_of[uid]
        m = _marker(frame_id, PLAN_NAMESPACE, i, Marker.LINE_STRIP)
        m.scale.x = float(line_width_m)
        m.color = _color(i, 1.0)
        m.text = uid
        m.points = _points(evaluate(plan.control_points[k], tau))
        out.append(m)
    return out


def loiter_circles(plan: FleetPlan, vehicle: Vehicle) -> dict:
    """``{index in the plan: LoiterCircle}`` of the UAVs whose hold circle exists.

    A UAV whose curve ends vertically has none (its followers refuse such a plan), and
    is left out rather than drawn wrong.
    """
    out = {}
    for k, uid in enumerate(plan.uav_ids):
        try:
            out[k] = plan.flight_of(uid, vehicle).loiter
        except InvalidInputError:
            continue
    return out


def circle_markers(plan: FleetPlan, circles: dict, *, frame_id: str = "map", samples: int = CIRCLE_SAMPLES,
                   line_width_m: float = CIRCLE_WIDTH_M, index_of=None) -> list:
    """One closed LINE_STRIP per entry of ``circles`` (index in ``plan`` -> LoiterCircle):
    ``samples`` points over one period from the entry point (the curve's end), in the
    direction flown, level at the circle's altitude (namespace LOITER_NAMESPACE, id =
    ``index_of[uid]``, by default the index in the plan, ``text`` = UAV id, the UAV's
    colour at CIRCLE_ALPHA)."""
    out = []
    for k in sorted(circles):
        i = k if index_of is None else index_of[plan.uav_ids[k]]
        circle: LoiterCircle = circles[k]
        s = np.linspace(0.0, circle.period_s, int(samples))
        xyz = circle.sample(s)[0]
        xyz[-1] = xyz[0]  # closed exactly, not within rounding of the angle 2 pi
        m = _marker(frame_id, LOITER_NAMESPACE, i, Marker.LINE_STRIP)
        m.scale.x = float(line_width_m)
        m.color = _color(i, CIRCLE_ALPHA)
        m.text = plan.uav_ids[k]
        m.points = _points(xyz)
        out.append(m)
    return out


def zone_markers(zones, plan: FleetPlan, *, frame_id: str = "map") -> list:
    """One CYLINDER per zone (namespace ZONE_NAMESPACE, id = its index): centred on the
    zone's axis, diameter 2 r, from z_min to z_max, an open bound ``ZONE_DRAW_MARGIN_M``
    beyond the plan's altitude range (module docstring)."""
    if not zones:
        return []
    tau = np.linspace(0.0, 1.0, CURVE_SAMPLES)
    z = np.concatenate([evaluate(P, tau)[:, 2] for P in plan.control_points])
    out = []
    for k, zone in enumerate(zones):
        lo = zone.z_min_m if np.isfinite(zone.z_min_m) else min(z.min(), zone.z_max_m) - ZONE_DRAW_MARGIN_M
        hi = zone.z_max_m if np.isfinite(zone.z_max_m) else max(z.max(), zone.z_min_m) + ZONE_DRAW_MARGIN_M
        m = _marker(frame_id, ZONE_NAMESPACE, k, Marker.CYLINDER)
        m.pose.position = Point(x=float(zone.center_m[0]), y=float(zone.center_m[1]), z=float(0.5 * (lo + hi)))
        m.scale.x = m.scale.y = 2.0 * zone.radius_m
        m.scale.z = float(hi - lo)
        m.color = ColorRGBA(r=ZONE_COLOR[0], g=ZONE_COLOR[1], b=ZONE_COLOR[2], a=ZONE_COLOR[3])
        m.text = f"no_fly_zones[{k}]"
        out.append(m)
    return out


def fleet_markers(layers, *, frame_id: str = "map") -> MarkerArray:
    """DELETEALL, then every marker of every layer (an iterable of marker lists), in order.

    Raises InvalidInputError when two markers share a (namespace, id): RViz2 would draw
    only one of them and flag the array.
    """
    out = MarkerArray()
    out.markers.append(delete_all(frame_id))
    seen = set()
    for layer in layers:
        for m in layer:
            key = (m.ns, m.id)
            if key in seen:
                raise InvalidInputError("markers", key, "two markers with one (namespace, id)")
            seen.add(key)
            out.markers.append(m)
    return out


def plan_markers(plan: FleetPlan, vehicle: Vehicle | None = None, *, frame_id: str = "map",
                 samples: int = CURVE_SAMPLES, line_width_m: float = CURVE_WIDTH_M, zones=()) -> MarkerArray:
    """The ``/fleet/plan_markers`` array of ``plan``: DELETEALL, the curves, given the
    ``vehicle`` whose limits set their radius the hold circles, and the no-fly ``zones``
    (NoFlyZone) it was solved against (module docstring)."""
    return in_force_markers([plan], vehicle, plan.uav_ids, frame_id=frame_id, zones=zones, samples=samples,
                            line_width_m=line_width_m)


def in_force_markers(plans, vehicle: Vehicle | None, uav_ids, *, frame_id: str = "map", zones=(),
                     samples: int = CURVE_SAMPLES, line_width_m: float = CURVE_WIDTH_M) -> MarkerArray:
    """The ``/fleet/plan_markers`` array of every UAV's plan in force: DELETEALL, each
    UAV's curve and (given ``vehicle``) hold circle from the plan it flies, and the no-fly
    ``zones``. ``plans``: FleetPlans naming each UAV once (oldest first,
    :func:`bcbs_ros.fleet.history.in_force`), the newest last; ``uav_ids``: the fleet, whose
    order gives each UAV's marker id and colour, so a UAV keeps both across named replans."""
    plans = list(plans)
    index_of = {uid: k for k, uid in enumerate(uav_ids)}
    layers = [curve_markers(p, frame_id=frame_id, samples=samples, line_width_m=line_width_m, index_of=index_of)
              for p in plans]
    if vehicle is not None:
        layers += [circle_markers(p, loiter_circles(p, vehicle), frame_id=frame_id, index_of=index_of)
                   for p in plans]
    if plans:
        layers.append(zone_markers(zones, plans[-1], frame_id=frame_id))
    return fleet_markers(layers, frame_id=frame_id)

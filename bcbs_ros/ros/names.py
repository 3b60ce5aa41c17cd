"""Where a per-UAV node (``follower``, ``sim_uav``) runs: its namespace and its ``uav_id``.

These nodes use relative topic names (``odom``, ``command/trajectory``, ...), so they
follow the namespace they are started in: ``--ros-args -r __ns:=/uav2`` gives
``/uav2/odom``, and ``uav_id`` defaults to the namespace's last segment (``uav2``).
Started without a namespace, the node is put in ``/<uav_id>`` (``uav_id`` from its
parameters, default ``uav1``): ``-p uav_id:=uav2`` keeps the topics ``/uav2/...``, and two
UAVs' nodes never share a fully qualified name (``/uav1/follower``, ``/uav2/follower``).
Remapping (``-r odom:=/elsewhere``) applies as to any relative name. A ``uav_id`` other
than the namespace's last segment is refused: the topics would belong to one UAV and the
diagnostics and plan row to another.

A node's namespace is fixed when it is created, and its parameters are read after, so
:func:`place_vehicle_node` reads the namespace and the ``uav_id`` override from a
short-lived probe node built from the same ROS arguments (no parameter services, no
rosout), then destroys it.
"""
from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node
from rclpy.parameter import Parameter

from ..core.errors import InvalidInputError
from .params import check_uav_id

#: uav_id of a node started with neither a namespace nor a uav_id.
DEFAULT_UAV_ID = "uav1"


@dataclass(frozen=True)
class Placement:
    """Where to create a per-UAV node.

    Attributes
    ----------
    namespace : the node's namespace, ``/<uav_id>`` or the one it was started in.
    uav_id : its UAV id (checked to be a ROS name).
    overrides : parameter overrides to pass on (``Node(parameter_overrides=...)``) when the
        node moves out of the root namespace: those that matched its name there (a params
        file keyed ``/follower``) would not match ``/<uav_id>/follower``.
    """

    namespace: str
    uav_id: str
    overrides: tuple


def place_vehicle_node(node_name: str, declared, *, context=None) -> Placement:
    """The placement of ``node_name`` under the process's ROS arguments (module docstring).

    ``declared`` : names of the parameters the node declares (those passed on).
    Raises InvalidInputError if ``uav_id`` is not a ROS name or disagrees with the namespace.
    """
    probe = Node(node_name, context=context, start_parameter_services=False, enable_rosout=False,
                 automatically_declare_parameters_from_overrides=True)
    try:
        namespace = probe.get_namespace()
        given = {name: probe.get_parameter(name) for name in declared if probe.has_parameter(name)}
        if probe.get_parameter("use_sim_time").value is True:
            given["use_sim_time"] = probe.get_parameter("use_sim_time")
    finally:
        probe.destroy_node()
    segment = namespace.rstrip("/").rsplit("/", 1)[-1]
    uav_id = given["uav_id"].value if "uav_id" in given else (segment or DEFAULT_UAV_ID)
    if not isinstance(uav_id, str):
        raise InvalidInputError("uav_id", uav_id, "must be a string")
    check_uav_id(uav_id)
    if segment and uav_id != segment:
        raise InvalidInputError("uav_id", uav_id, f"disagrees with the namespace '{namespace}', whose last "
                                f"segment '{segment}' is the uav_id it implies; give one or make them agree")
    if segment:
        return Placement(namespace, uav_id, ())
    return Placement(f"/{uav_id}", uav_id, tuple(Parameter(p.name, p.type_, p.value) for p in given.values()))


def check_placed(node: Node, placement: Placement) -> None:
    """Raise InvalidInputError if ``node`` did not land in ``placement.namespace`` (an
    explicit ``-r __ns:=/`` overrides the namespace given at creation)."""
    if node.get_namespace() != placement.namespace:
        raise InvalidInputError("namespace", node.get_namespace(),
                                f"a per-UAV node needs a namespace (expected '{placement.namespace}')")


class VehicleNode(Node):
    """A per-UAV node placed as the module docstring says; ``params_of(uav_id)`` gives its
    Param list with that uav_id as the default. Sets ``self.uav_id``."""

    def __init__(self, node_name: str, params_of):
        placement = place_vehicle_node(node_name, [p.name for p in params_of(DEFAULT_UAV_ID)])
        super().__init__(node_name, namespace=placement.namespace, parameter_overrides=list(placement.overrides))
        check_placed(self, placement)
        self.uav_id = placement.uav_id

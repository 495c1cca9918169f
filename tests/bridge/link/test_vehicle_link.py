import ast
import inspect

from gasswarm.bridge import link_supervision, runner, swarm_picture, vehicle_run
from gasswarm.bridge.link.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.link.vehicle_link import VehicleLink


def test_the_link_interface_is_the_one_the_runner_uses():
    """Every member of the link the runner touches is on VehicleLink, and MavlinkVehicle
    implements them all (a second backend would have to as well)."""
    def is_link(node) -> bool:  # r.link, other.link, or a local named link
        return (isinstance(node, ast.Attribute) and node.attr == "link") or \
            (isinstance(node, ast.Name) and node.id == "link")

    used = {node.attr for module in (runner, link_supervision, swarm_picture, vehicle_run)
            for node in ast.walk(ast.parse(inspect.getsource(module)))
            if isinstance(node, ast.Attribute) and is_link(node.value)}
    assert {"state", "mode", "seconds_since_heartbeat", "start_setpoints"} <= used  # the check sees them
    # abstract, annotated, or given a default on the interface itself (peers: none by default)
    declared = set(VehicleLink.__abstractmethods__) | set(VehicleLink.__annotations__) | \
        {n for n in vars(VehicleLink) if not n.startswith("_")}
    assert used <= declared, used - declared
    assert not MavlinkVehicle.__abstractmethods__

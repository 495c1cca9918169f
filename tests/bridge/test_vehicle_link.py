import ast
import inspect

from gasswarm.bridge import runner
from gasswarm.bridge.mavlink_vehicle import MavlinkVehicle
from gasswarm.bridge.vehicle_link import VehicleLink


def test_the_link_interface_is_the_one_the_runner_uses():
    """Every member of the link the runner touches is on VehicleLink, and MavlinkVehicle
    implements them all (a second backend would have to as well)."""
    def is_link(node) -> bool:  # r.link, other.link, or a local named link
        return (isinstance(node, ast.Attribute) and node.attr == "link") or \
            (isinstance(node, ast.Name) and node.id == "link")

    used = {node.attr for node in ast.walk(ast.parse(inspect.getsource(runner)))
            if isinstance(node, ast.Attribute) and is_link(node.value)}
    assert {"state", "mode", "seconds_since_heartbeat", "start_setpoints"} <= used  # the check sees them
    declared = set(VehicleLink.__abstractmethods__) | set(VehicleLink.__annotations__)
    assert used <= declared, used - declared
    assert not MavlinkVehicle.__abstractmethods__

import numpy as np
import pytest

from gasswarm.core.geofence import PolygonFence


def test_polygon_fence_inside_and_boundary_normals():
    fence = PolygonFence(((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)))
    assert fence.inside((5.0, 5.0)) and not fence.inside((11.0, 5.0))
    b, n = min(fence.boundary(np.array([9.0, 5.0])), key=lambda x: x[0])
    assert b == pytest.approx(1.0) and n == pytest.approx([1.0, 0.0])
    b, n = min(fence.boundary(np.array([12.0, 5.0])), key=lambda x: abs(x[0]))
    assert b == pytest.approx(-2.0) and n == pytest.approx([1.0, 0.0])
    with pytest.raises(ValueError, match="at least 3 vertices"):
        PolygonFence(((0.0, 0.0), (1.0, 1.0)))


@pytest.mark.parametrize("vertices", [((0.0, 0.0), (10.0, 0.0), (0.0, 10.0)), ((0.0, 0.0), (0.0, 10.0), (10.0, 0.0))])
def test_the_push_on_a_polygon_edge_points_out_whichever_way_it_winds(vertices):
    fence = PolygonFence(vertices)
    on_edge = np.array([5.0, 0.0])  # on the edge from (0, 0) to (10, 0): outside is east < 0
    pieces = fence.boundary(on_edge)
    d, normal = min(pieces, key=lambda x: abs(x[0]))
    assert abs(d) < 1e-9 and normal[1] == pytest.approx(-1.0)  # outward: towards east < 0

"""The one controller registry: one spelling, and errors that name the field, the value and
what is allowed."""

import pytest

from gasswarm.config.base import ConfigError
from gasswarm.config.controller_registry import build_controller, names
from gasswarm.core.sensor_frame import SensorGeometry

RING = SensorGeometry.ring(6, 0.25)


def test_every_kind_builds_by_its_one_name():
    needs = {"surge_cast", "infotaxis", "swarm_infotaxis", "swarm_belief"}
    for name in names():
        assert build_controller(name, RING, **({"threshold": 1.0} if name in needs else {})) is not None
    assert all("-" not in n for n in names())


@pytest.mark.parametrize("name, params, says", [
    ("vector-sum", {}, "controller kind 'vector-sum' unknown (it is spelt vector_sum); one of: infotaxis, moth_cast, policy, "
                       "source_estimator, surge_cast, swarm_belief, swarm_infotaxis, vector_sum"),
    ("vector_sum", {"speed_mps": -1}, "speed_mps: Input should be greater than 0 (got -1)"),
    ("vector_sum", {"spede": 1}, "spede: Extra inputs are not permitted; the fields are: kind, speed_mps"),
    ("vector_sum", {"speed_gain_mps": 2, "max_speed_mps": 3},
     "controller.speed_gain_mps is gone: use speed_mps (the cruise speed, m/s: M is normalised); "
     "controller.max_speed_mps is gone"),
    ("infotaxis", {"threshold": 1.0, "share": True}, "kind swarm_infotaxis folds in the readings"),
])
def test_a_mistake_names_the_field_the_value_and_what_is_allowed(name, params, says):
    with pytest.raises(ConfigError) as e:
        build_controller(name, RING, **params)
    assert says in str(e.value)

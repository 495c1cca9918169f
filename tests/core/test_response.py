"""The one response model: the look-ahead's one-vehicle path is the batched arithmetic."""

import numpy as np
from hypothesis import given, settings, strategies as st

from gasswarm.core.response import RESPONSES, ResponseModel, predicted_displacement

speeds = st.floats(-6.0, 6.0)
models = st.one_of(st.sampled_from(list(RESPONSES.values())),
                   st.builds(ResponseModel, st.floats(0.05, 2.0), st.floats(0.5, 6.0),
                             st.one_of(st.none(), st.floats(1.0, 20.0)), st.floats(0.0, 0.5)))


@settings(max_examples=300, deadline=None)
@given(st.tuples(speeds, speeds), st.tuples(speeds, speeds), st.tuples(speeds, speeds), st.floats(0.0, 2.0), models)
def test_one_vehicle_moves_as_the_batch_says(vel, cmd, accel, horizon_s, model):
    one = predicted_displacement(np.array(vel), np.array(cmd), horizon_s, model, np.array(accel))
    # the same vehicle twice in a batch: the array path
    batch = predicted_displacement(np.array([vel, vel]), np.array([cmd, cmd]), horizon_s, model,
                                   np.array([accel, accel]))
    assert one.shape == (2,)
    assert np.array_equal(one, batch[0]), one - batch[0]  # to the bit: the simulators must agree to 1e-9 m


def test_a_vehicle_at_its_command_keeps_going_and_one_at_rest_starts_late():
    m = RESPONSES["ardupilot"]
    np.testing.assert_allclose(predicted_displacement(np.array([2.0, 0.0]), np.array([2.0, 0.0]), 0.8, m), [1.6, 0.0],
                               atol=1e-9)
    moved = predicted_displacement(np.array([0.0, 0.0]), np.array([2.0, 0.0]), 0.8, m)
    assert 0 < moved[0] < 2.0 * (0.8 - m.dead_s) and moved[1] == 0.0  # dead time, then the lag
    assert predicted_displacement(np.zeros((1, 1, 2)), np.ones((1, 1, 2)), 0.8, m).shape == (1, 1, 2)

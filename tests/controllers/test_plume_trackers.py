"""Surge-cast, infotaxis and the swarm method: what each does with a hit, a miss and a wind,
and the one-vehicle path (decide) against the batched one (decide_batch)."""

import numpy as np
import pytest

from gasswarm.controllers.infotaxis import InfotaxisController
from gasswarm.controllers.source_belief import SourceBelief
from gasswarm.controllers.stopping import UntilStoppingRule, StoppingRule
from gasswarm.controllers.surge_cast import SurgeCastController
from gasswarm.controllers.swarm_belief import SwarmBeliefController, least_standoff_m
from gasswarm.core.batch import BatchObservation, SharedReadings
from gasswarm.core.sensor_frame import SensorFrame, SensorGeometry
from tests.helpers import state_at

GEOM = SensorGeometry.ring(4, 0.2)
WIND = np.array([[[0.0, 1.0]]])  # blowing east: upwind is west


def obs(level, pos=(0.0, 20.0), wind=WIND, dt=0.25, shared=None):
    values = np.full((1, 1, 4), float(level))
    return BatchObservation(values, np.ones(values.shape, bool), GEOM.positions_body_m[None, None],
                            np.array([[pos]], dtype=float), dt, wind_ne_mps=wind, shared=shared)


def test_surge_cast_surges_upwind_on_a_hit_then_casts_crosswind_wider_and_wider():
    ctl = SurgeCastController(threshold=5.0, speed_mps=1.0, surge_s=1.0, cast_width_m=1.0, cast_growth=2.0)
    v = ctl.decide_batch(obs(50.0)).vel_ne_mps[0, 0]
    assert v == pytest.approx([0.0, -1.0])  # against the wind
    for _ in range(4):  # 1 s of surge after the last hit
        assert ctl.decide_batch(obs(0.0)).vel_ne_mps[0, 0] == pytest.approx([0.0, -1.0])
    sides, widths = [], []
    for _ in range(60):
        v = ctl.decide_batch(obs(0.0)).vel_ne_mps[0, 0]
        assert abs(v[1]) < 1e-9 and abs(v[0]) == pytest.approx(1.0)  # crosswind
        sides.append(np.sign(v[0]))
        widths.append(ctl.width_m[0, 0])
    assert len(set(sides)) == 2 and widths[-1] > widths[0]


def test_surge_cast_holds_without_a_wind():
    assert SurgeCastController(5.0).decide_batch(obs(50.0, wind=None)).hold.all()


def belief():
    return SourceBelief((-10.0, 10.0, 0.0, 40.0))


def test_infotaxis_heads_upwind_after_hits():
    ctl = InfotaxisController(belief(), 5.0)
    for _ in range(8):
        cmd = ctl.decide_batch(obs(50.0))
    assert cmd.vel_ne_mps[0, 0, 1] < 0  # west: towards where the source must be


def test_the_swarm_method_uses_what_the_others_share():
    shared_hit = SharedReadings(np.array([[[[4.0, 15.0], [-4.0, 15.0]]]]), np.array([[[40.0, 0.0]]]),
                                np.ones((1, 1, 2), bool))
    alone, told = SwarmBeliefController(belief(), 5.0), SwarmBeliefController(belief(), 5.0)
    alone_ignoring = SwarmBeliefController(belief(), 5.0, share=False)
    for _ in range(10):
        alone.decide_batch(obs(0.0))
        told.decide_batch(obs(0.0, shared=shared_hit))
        alone_ignoring.decide_batch(obs(0.0, shared=shared_hit))
    m_alone, m_told = alone.belief.mean_and_spread()[0][0, 0], told.belief.mean_and_spread()[0][0, 0]
    # a neighbour's hit at north +4 pulls the posterior north; unshared, nothing moves
    assert m_told[0] > m_alone[0] + 1.0
    assert alone_ignoring.belief.mean_and_spread()[0][0, 0] == pytest.approx(m_alone)


def test_the_swarm_method_spreads_across_the_wind_by_rank():
    """Three robots with the same belief aim at points across the wind, one per rank."""
    ctl = SwarmBeliefController(belief(), 5.0)
    pos = np.array([[[-3.0, 30.0], [0.0, 30.0], [3.0, 30.0]]])
    others = np.array([[[1, 2], [0, 2], [0, 1]]])
    shared = SharedReadings(pos[0][others[0]][None], np.zeros((1, 3, 2)), np.zeros((1, 3, 2), bool))
    values = np.zeros((1, 3, 4))
    o = BatchObservation(values, np.ones(values.shape, bool), np.broadcast_to(GEOM.positions_body_m, (1, 3, 4, 2)),
                         pos, 0.25, wind_ne_mps=np.broadcast_to(WIND, (1, 3, 2)), shared=shared)
    ctl.decide_batch(o)
    north = ctl.target_ne_m[0, :, 0]
    assert north[0] < north[1] < north[2] and north[2] - north[0] > 2.0  # in the robots' order, apart


def test_one_vehicle_decide_hears_peers_and_stops_by_its_rule():
    ctl = UntilStoppingRule(SwarmBeliefController(belief(), 5.0), StoppingRule(threshold=500.0, confirm_ticks=2))
    frame = lambda t, v: SensorFrame(t, np.full(4, v), np.full(4, v), np.ones(4, bool), GEOM,  # noqa: E731
                                     wind_ne_mps=np.array([0.0, 1.0]))
    for k in range(10):
        ctl.hear(2, [4.0, 15.0], 40.0)
        cmd = ctl.decide(frame(-2.0 + 0.2 * k, 0.0), state_at(0.0, 20.0))
        assert not cmd.hold and not cmd.done
    assert ctl.inner.belief.mean_and_spread()[0][0, 0, 0] > 0.5  # the peer's hit counted
    ctl.decide(frame(0.2, 900.0), state_at(0.0, 20.0))
    cmd = ctl.decide(frame(0.4, 900.0), state_at(0.0, 20.0))
    assert cmd.done and cmd.outcome == "source_found"


def test_one_vehicle_without_an_anemometer_holds():
    ctl = SurgeCastController(5.0)
    frame = SensorFrame(0.0, np.full(4, 50.0), np.full(4, 50.0), np.ones(4, bool), GEOM)
    assert ctl.decide(frame, state_at(0.0, 0.0)).hold


@pytest.mark.parametrize("make", [lambda: SurgeCastController(5.0), lambda: InfotaxisController(belief(), 5.0),
                                  lambda: SwarmBeliefController(belief(), 5.0)])
def test_with_no_valid_sensor_a_tracker_holds_and_learns_nothing(make):
    ctl = make()
    o = obs(0.0)
    dead = BatchObservation(o.values, np.zeros(o.valid.shape, bool), o.basis_ned_m, o.pos_ne_m, o.dt_s,
                            wind_ne_mps=o.wind_ne_mps)
    for _ in range(20):
        cmd = ctl.decide_batch(dead)
        assert cmd.hold.all() and not cmd.vel_ne_mps.any()
    if hasattr(ctl, "belief"):  # a dead array is not twenty misses
        assert np.ptp(ctl.belief.log_post) == 0.0


def test_a_decaying_mox_reading_is_no_hit_however_high():
    from gasswarm.controllers.batch_controller import HitDetector
    from gasswarm.fields.mox_sensor import MoxSensorModel

    mox = MoxSensorModel()
    plain, told = HitDetector(5.0), HitDetector(5.0, mox_decay_s=mox.tau_decay_s)
    seen_plain, seen_told = [], []
    for k in range(200):  # 10 s in a plume of 100, then 40 s out of it, at 4 Hz
        y = mox.update(np.full(4, 100.0 if k < 40 else 0.0), 0.25)
        o = obs(0.0)
        o = BatchObservation(y[None, None], o.valid, o.basis_ned_m, o.pos_ne_m, 0.25, wind_ne_mps=WIND)
        seen_plain.append(bool(plain(o)[0, 0])), seen_told.append(bool(told(o)[0, 0]))
    assert all(seen_plain[8:40]) and all(seen_told[8:40])  # exposed: a hit either way
    late_plain = sum(seen_plain[44:])  # out of the plume: the reading stays above 5 for ~45 s
    assert late_plain > 100 and sum(seen_told[44:]) == 0
    with pytest.raises(ValueError, match="mox_decay_s"):
        HitDetector(5.0, mox_decay_s=0.0)


def test_a_lagged_reading_is_put_where_the_robot_was():
    ctl = InfotaxisController(belief(), 5.0, reading_lag_s=1.0)
    for k in range(8):  # 0.25 s ticks, moving 1 m a tick
        where = ctl._where_read(obs(0.0, pos=(0.0, 30.0 - k)))
    assert where[0, 0] == pytest.approx([0.0, 30.0 - 7 + 4])  # four ticks back
    assert InfotaxisController(belief(), 5.0)._where_read(obs(0.0, pos=(1.0, 2.0)))[0, 0] == pytest.approx([1.0, 2.0])


def test_the_swarm_method_takes_no_nan_or_inf_and_its_target_stays_in_the_search_area():
    """Finding 8: 20 spoofed hits, some inf, put the posterior mean at [8, 0]; 200 spoofed peers
    sending NaN sent the target to [201.7, 25.9], 190 m outside the search area."""
    ctl = SwarmBeliefController(belief(), 5.0)
    frame = lambda t: SensorFrame(t, np.zeros(4), np.zeros(4), np.ones(4, bool), GEOM,  # noqa: E731
                                  wind_ne_mps=np.array([0.0, 1.0]))
    for k in range(40):
        for peer in range(20, 220):
            ctl.hear(peer, (-9.0, 30.0), float("nan"))
            ctl.hear(peer + 1000, (8.0, 20.0), float("inf"))
            ctl.hear(peer + 2000, (float("nan"), 20.0), 99.0)
        ctl.decide(frame(0.2 * k), state_at(0.0, 30.0))
    assert ctl._heard == {}  # none of it was evidence
    mean, _ = ctl.belief.mean_and_spread()
    assert np.all(np.isfinite(mean))
    # many heard, far off to one side: the rank offset cannot take the target out of the area
    crowd = SwarmBeliefController(belief(), 5.0)
    for k in range(5):
        for peer in range(20, 220):
            crowd.hear(peer, (-9.0 - 0.01 * peer, 30.0), 0.0)
        crowd.decide(frame(0.2 * k), state_at(0.0, 30.0))
    n0, n1, e0, e1 = crowd.belief.bounds_m
    t = crowd.target_ne_m[0, 0]
    assert n0 <= t[0] <= n1 and e0 <= t[1] <= e1, t


class TightBelief(SourceBelief):
    """A posterior held at `place` with `spread` (m), whatever is read: the spiral's geometry alone."""

    def __init__(self, place, spread):
        super().__init__((-10.0, 10.0, 0.0, 40.0))
        self.place, self.spread = np.asarray(place, dtype=float), spread

    def mean_and_spread(self):
        return np.broadcast_to(self.place, (1, 1, 2)).copy(), np.full((1, 1), self.spread)

    def local_mean(self, radius_cells: int = 1):
        return np.broadcast_to(self.place, (1, 1, 2)).copy()


@pytest.mark.parametrize("spread", [0.3, 0.6, 1.2])
def test_the_spiral_is_never_wider_than_the_posterior(spread):
    """Committed (spread < commit_m 1.5), the robot circles the likeliest place no wider than the
    spread (0.4 m at the least): a spiral grown to its 2 m kept live finders circling 1.5-2.5 m
    out, never within declare_m (0.7 m) of the place, for 40 s."""
    ctl = SwarmBeliefController(TightBelief((0.0, 5.0), spread), 5.0)
    for k in range(200):  # 50 s: unbounded, the spiral would have grown to max_spiral_m (2 m)
        ctl.decide_batch(obs(0.0, pos=(0.0, 5.5), dt=0.25))
        assert np.linalg.norm(ctl.target_ne_m[0, 0] - (0.0, 5.0)) <= max(0.4, spread) + 1e-9
    assert ctl.searching.tolist() == [[True]]  # alone, it is the one that searches


@pytest.mark.parametrize("standoff", [3.5, 4.5])
def test_the_others_wait_standoff_m_downwind_of_the_likeliest_place(standoff):
    """Committed, a robot further from the place than a peer waits `standoff_m` from it, downwind
    (the wind blows east), on its side of the wind: at PX4's 4 m kept apart a 3.5 m stand-off
    held the finder off the place (least_standoff_m)."""
    place = np.array([0.0, 5.0])
    ctl = SwarmBeliefController(TightBelief(place, 0.5), 5.0, standoff_m=standoff)
    near = SharedReadings(np.array([[[[0.0, 5.2]]]]), np.zeros((1, 1, 1)), np.ones((1, 1, 1), bool))
    ctl.decide_batch(obs(0.0, pos=(-3.0, 9.0), shared=near))
    wait = ctl.target_ne_m[0, 0]
    assert ctl.searching.tolist() == [[False]]  # the peer nearer the place searches it
    assert np.linalg.norm(wait - place) == pytest.approx(standoff)
    assert wait[1] > place[1] and wait[0] < place[0]  # downwind (east), on its own side of the peer (south)


def test_the_two_that_wait_take_opposite_sides_of_the_wind_wherever_the_searcher_is():
    """Three robots, the searcher at the place and both others south of it: each waiter ranks
    itself among the waiters only. Ranked with the searcher, both took the south side and stood
    3 m apart there, one so near the place that the separation kept the searcher off the source
    (the walls setting as flown: 6 of its 12 misses)."""
    place = np.array([0.0, 5.0])
    searcher, a, b = (0.0, 5.2), (-2.0, 9.0), (-4.0, 9.0)

    def waits(own, others):
        ctl = SwarmBeliefController(TightBelief(place, 0.5), 5.0)
        k = len(others)
        heard = SharedReadings(np.array([[others]], dtype=float), np.zeros((1, 1, k)), np.ones((1, 1, k), bool))
        ctl.decide_batch(obs(0.0, pos=own, shared=heard))
        assert ctl.searching.tolist() == [[False]]
        return ctl.target_ne_m[0, 0]

    wait_a, wait_b = waits(a, [searcher, b]), waits(b, [searcher, a])
    for w in (wait_a, wait_b):
        assert np.linalg.norm(w - place) == pytest.approx(3.5) and w[1] > place[1]  # downwind, standoff_m out
    assert wait_a[0] > place[0] > wait_b[0]  # the nearer one north of the wind's line, the other south
    assert np.linalg.norm(wait_a - wait_b) > 3.0  # further apart than the separation kept as flown
    # a peer heard far from the place (landed, or last heard elsewhere) is not one of those waiting
    far = (30.0, 30.0)
    np.testing.assert_allclose(waits(a, [searcher, b, far]), wait_a)
    np.testing.assert_allclose(waits(b, [far, a, searcher]), wait_b)


@pytest.mark.parametrize("far", [False, True])
@pytest.mark.parametrize("own, north", [((-3.0, 9.0), False), ((3.0, 9.0), True)])
def test_the_only_one_waiting_waits_on_its_own_side_of_the_searcher(own, north, far):
    """Two robots (or the third too far off to be waiting): the waiter keeps to its side of the
    searcher, north or south of it, whichever it is on (the reviewer's case: ranked among the
    waiters alone, it always took the south side and crossed the wind's line to get there)."""
    place = np.array([0.0, 5.0])
    ctl = SwarmBeliefController(TightBelief(place, 0.5), 5.0)
    peers = [[0.0, 5.2], [-30.0, 30.0]] if far else [[0.0, 5.2]]
    k = len(peers)
    heard = SharedReadings(np.array([[peers]]), np.zeros((1, 1, k)), np.ones((1, 1, k), bool))
    ctl.decide_batch(obs(0.0, pos=own, shared=heard))
    wait = ctl.target_ne_m[0, 0]
    assert (wait[0] > place[0]) == north and wait[1] > place[1], wait


@pytest.mark.parametrize("keep, least", [(None, 3.5), (3.0, 3.5), (4.0, 4.5), (6.0, 6.5)])
def test_the_least_standoff_is_past_the_separation_kept(keep, least):
    assert least_standoff_m(keep) == least


def test_each_robot_says_whether_it_would_declare_the_source():
    """declaring (E, R): the posterior tighter than declare_m, the robot within declare_m of the
    place, a hit now; decide() declares for the one vehicle on the same test."""
    at = SwarmBeliefController(TightBelief((0.0, 5.0), 0.5), 5.0)
    at.decide_batch(obs(50.0, pos=(0.0, 5.3)))
    assert at.declaring.tolist() == [[True]] and at.found()
    for ctl, level, pos in ((SwarmBeliefController(TightBelief((0.0, 5.0), 0.5), 5.0), 0.0, (0.0, 5.3)),  # no hit
                            (SwarmBeliefController(TightBelief((0.0, 5.0), 0.5), 5.0), 50.0, (0.0, 6.0)),  # 1 m off
                            (SwarmBeliefController(TightBelief((0.0, 5.0), 0.9), 5.0), 50.0, (0.0, 5.3))):  # wide
        ctl.decide_batch(obs(level, pos=pos))
        assert ctl.declaring.tolist() == [[False]] and not ctl.found()

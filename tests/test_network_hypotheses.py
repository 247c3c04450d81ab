"""Systematic errors in geodetic networks: a station's set measured with the instrument
off its mark (a centring error), and a GNSS session with a common bias; named by the
loop as a whole, with the planted error as their estimate; the generator's plain
networks unchanged by them."""
import numpy as np
import pytest

import snoop
from snoop.io.network import read_gama_case
from snoop.screening import ScreenSettings
from snoop.synthetic.network import direction_distance_network, gnss_network


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_centring_error_names_the_station_set(seed, tmp_path):
    """Station P8's set (eight directions, two distances) measured 12 mm off the mark."""
    delta = np.array([0.009, -0.008])
    net = direction_distance_network(5, 4, seed=seed, centring={"P8": tuple(delta)})
    sr = snoop.screen(read_gama_case(net.write(tmp_path / "n.gkf")))
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == ["set at P8"], [e.label for e in sr.kept_out]
    h = hyps[0].hypothesis
    est, sig = np.array(h.estimate), np.array(h.sigma)
    assert h.type == "station-setup" and h.parameters == ["dx", "dy"]
    assert np.all(np.abs(est - delta) <= 3 * sig), (est, delta, sig)
    assert not [e for e in sr.kept_out if e.kind != "hypothesis" and e.group == "P8"]
    assert sr.runs[-1].significant == 0


@pytest.mark.parametrize("seed", [0, 1, 3])
def test_a_biased_gnss_session_is_named(seed, tmp_path):
    """16 points, vectors to the five nearest, sessions of four vectors (block-diagonal
    covariances); session 3 biased by (15, -12, 20) mm, 3 to 4 sigmas per component."""
    bias = np.array([0.015, -0.012, 0.020])
    net = gnss_network(16, seed=seed, neighbours=5, session_size=4, session_bias={3: tuple(bias)})
    sr = snoop.screen(read_gama_case(net.write(tmp_path / "g.gkf")))
    hyps = [e for e in sr.kept_out if e.kind == "hypothesis"]
    assert [e.point for e in hyps] == ["session vectors 3"], [e.label for e in sr.kept_out]
    h = hyps[0].hypothesis
    est, sig = np.array(h.estimate), np.array(h.sigma)
    assert h.type == "session-bias" and h.observations == 12
    assert np.all(np.abs(est - bias) <= 3 * sig), (est, bias, sig)
    assert len(sr.kept_out) == 1


@pytest.mark.parametrize("seed", range(3))
def test_networks_without_systematic_errors_are_unchanged(seed, tmp_path):
    from snoop.synthetic.network import Blunder
    from snoop.data.network import GON
    net = direction_distance_network(5, 4, seed=seed, blunders=[Blunder("distance", "P7", "P8", 0.04),
                                                                Blunder("direction", "P12", "P13", 25e-4 * GON)])
    gn = gnss_network(16, seed=seed, neighbours=5, session_size=4)
    for path in (net.write(tmp_path / "d.gkf"), gn.write(tmp_path / "g.gkf")):
        case = read_gama_case(path)
        on, off = snoop.screen(case), snoop.screen(case, ScreenSettings(hypotheses=False))
        assert [e.label for e in on.eliminations] == [e.label for e in off.eliminations]

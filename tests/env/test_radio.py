"""Radio model (SPEC 3, paper eq. 1-4): worked values, antenna, symmetry, fading, mobility."""

import itertools

import numpy as np
import pytest

from ugvbench.env import CommNavCore, scenario_config
from ugvbench.env.radio import RadioModel, sir_db


def test_spec_worked_values():
    np.testing.assert_allclose(sir_db([[0.3, 0.0], [-0.5, -0.5]]), [4.33, 3.01], atol=0.01)
    np.testing.assert_allclose(sir_db([[0.3, 0.0]], mobile_bs=(0.5, -0.5)), [-1.71], atol=0.01)


def test_antenna_peak_gain_is_on_boresight_near_the_downtilt():
    model = RadioModel(scenario_config("main"))
    theta = np.linspace(90.0, 180.0, 9001)
    phi = np.deg2rad(np.linspace(-180.0, 180.0, 361))[:, None]
    gain = model.antenna_gain_db(phi, theta[None, :])
    i, j = np.unravel_index(np.argmax(gain), gain.shape)
    assert gain.max() == pytest.approx(16.76, abs=0.01)
    assert np.rad2deg(phi[i, 0]) == pytest.approx(0.0)
    assert 99.0 < theta[j] < 101.0  # 10 degrees electrical downtilt
    # a point behind the antenna is attenuated by the capped 30 dB
    back = model.antenna_gain_db(np.pi, 100.0)
    assert gain.max() - back > 25.0


def test_fused_power_equals_the_readable_formula():
    model = RadioModel(scenario_config("main"))
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, (500, 2))
    sites = model.site_positions(np.array([[0.2, -0.1]]))
    d = pts[:, None, :] - sites[None]
    d2 = np.hypot(d[..., 0], d[..., 1])
    d3 = np.maximum(np.sqrt(d2**2 + model.dh_km**2), 0.035)
    theta = 90.0 + np.degrees(np.arctan2(model.dh_km, d2))
    phi = np.arctan2(d[..., 1], d[..., 0])[..., None] - model.boresights
    expected = (
        20.0 - 128.1 - 37.6 * np.log10(d3)[..., None] + model.antenna_gain_db(phi, theta[..., None])
    )
    np.testing.assert_allclose(
        model.mean_power_dbm(pts, sites), expected.reshape(500, -1), atol=1e-9
    )


def test_layout_is_symmetric_under_120_degree_rotation():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.9, 0.9, (200, 2))
    a = np.deg2rad(120.0)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    np.testing.assert_allclose(sir_db(pts), sir_db(pts @ rot.T), atol=1e-9)
    np.testing.assert_allclose(sir_db(pts), sir_db(pts @ rot.T @ rot.T), atol=1e-9)


def test_fading_has_mean_one_in_linear_power():
    core = CommNavCore(scenario_config("main"), num_envs=200)
    core.reset(seed=1)
    fading = core._fading
    assert fading is not None and fading.size > 100_000
    assert fading.mean() == pytest.approx(1.0, abs=0.01)
    assert fading.var() == pytest.approx(1.0, abs=0.03)  # Exp(1): Rayleigh power
    # the faded serving power of one point, averaged over draws, is its mean power
    model = core.radio
    pts = np.array([[0.3, 0.1]])
    mean = model.mean_power_mw(pts, model.site_positions(np.zeros((1, 2))))[0]
    draws = np.random.default_rng(2).exponential(1.0, size=(100_000, mean.size))
    np.testing.assert_allclose((mean * draws).mean(axis=0), mean, rtol=0.03)


def test_faded_sir_needs_a_generator_and_varies():
    with pytest.raises(ValueError, match="rng"):
        sir_db([[0.3, 0.0]], fading=True)
    pts = np.tile([[0.3, 0.0]], (5000, 1))
    faded = sir_db(pts, fading=True, rng=np.random.default_rng(0))
    assert faded.std() > 1.0
    assert abs(np.median(faded) - sir_db([[0.3, 0.0]])[0]) < 3.0


def test_sir_falls_as_the_serving_mobile_bs_moves_away():
    model = RadioModel(scenario_config("main"))
    point = np.array([[0.1, 0.05]])
    served = np.argmax(model.mean_power_mw(point, model.site_positions(np.zeros((1, 2))))[0])
    assert served < 3  # a cell of the mobile BS (site 0)
    path = [(0.0, 0.0), (-0.1, -0.1), (-0.2, -0.2), (-0.35, -0.35)]
    sir = [sir_db(point, mobile_bs=p)[0] for p in path]
    assert all(b < a for a, b in itertools.pairwise(sir)), sir


def test_noise_turns_sir_into_a_lower_sinr():
    cfg = scenario_config("main", noise_dbm=-65.0)
    noisy = RadioModel(cfg).sir_at(np.array([[0.9, 0.9]]), np.zeros((1, 2)))
    clean = RadioModel(scenario_config("main")).sir_at(np.array([[0.9, 0.9]]), np.zeros((1, 2)))
    assert noisy[0] < clean[0]


def test_points_must_be_n_by_2():
    with pytest.raises(ValueError, match=r"points: expected an array shaped \(n, 2\)"):
        sir_db([0.3, 0.0])


def _linear_powers(model: RadioModel, pts: np.ndarray, sites: np.ndarray) -> np.ndarray:
    """Eq. 2-4 written out in the linear domain, one cell at a time: the reference."""
    c = model.config
    out = np.empty((len(pts), len(sites) * model.n_sectors))
    for p, (x, y) in enumerate(pts):
        for s, (sx, sy) in enumerate(sites):
            r = np.hypot(x - sx, y - sy)
            d = np.sqrt(r**2 + model.dh_km**2)
            elev = np.arctan2(model.dh_km, r)  # theta - 90 deg
            cos_theta = -model.dh_km / d if d > 0 else 0.0
            af = model._array_sum_sq(np.array(cos_theta)) / c.array_elements
            link = 10 ** ((c.tx_power_dbm - c.pathloss_db_at_1km) / 10)
            link *= max(d, c.min_distance_km) ** -c.pathloss_exponent * af
            for i, b in enumerate(model.boresights):
                phi = np.angle(np.exp(1j * (np.arctan2(y - sy, x - sx) - b)))
                att = min(model._k_att * (phi**2 + elev**2), c.element_max_atten_db)
                out[p, s * model.n_sectors + i] = link * 10 ** ((c.element_max_gain_db - att) / 10)
    return out


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"ugv_height_m": 25.0},  # dh = 0: the elevation is 0 everywhere
        {"ugv_height_m": 40.0, "downtilt_deg": -5.0},  # UGVs above the antennas
        {"sector_boresights_deg": (200.0, -300.0, 45.0, 700.0)},  # outside (-180, 180]
    ],
)
def test_log_domain_powers_equal_the_linear_formula(overrides):
    """The fused log-domain evaluation (cell_powers) against eq. 2-4 cell by cell, including
    points on a site (distance 0), under the distance floor, and far away."""
    model = RadioModel(scenario_config("main", **overrides))
    sites = model.site_positions(np.array([[0.2, -0.1]]))
    rng = np.random.default_rng(4)
    pts = np.concatenate(
        [
            rng.uniform(-1, 1, (60, 2)),
            sites[:2],  # exactly on a site
            sites[0] + np.array([[0.01, 0.0], [0.0, -0.02], [1e-9, 1e-9]]),  # under the 35 m floor
            [[30.0, -40.0], [0.2, 5.0]],  # far
        ]
    )
    np.testing.assert_allclose(
        model.mean_power_mw(pts, sites), _linear_powers(model, pts, sites), rtol=1e-12, atol=0
    )


def test_sir_db_equals_the_definition_with_fading():
    """sir_db (max of the mean powers, gathered fading gain, one sum) against eq. 1 as written."""
    model = RadioModel(scenario_config("main"))
    rng = np.random.default_rng(5)
    mean = model.mean_power_mw(rng.uniform(-1, 1, (50, 2)), model.site_positions(np.zeros((1, 2))))
    fading = rng.exponential(1.0, mean.shape)
    expected = []
    for p, h in zip(mean, fading, strict=True):
        i = int(np.argmax(p))
        expected.append(10 * np.log10(p[i] * h[i] / (np.dot(p, h) - p[i] * h[i])))
    np.testing.assert_allclose(model.sir_db(mean, fading), expected, rtol=1e-12)
    np.testing.assert_allclose(model.sir_db(mean.T, fading.T, axis=0), expected, rtol=1e-12)

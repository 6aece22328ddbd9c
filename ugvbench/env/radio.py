"""Cellular radio model of the CommNav arena (SPEC section 3; paper eq. 1-4).

Seven three-sector sites (21 cells): site 0 is the mobile BS, sites 1..6 sit on a ring.
The received power from cell m at a UGV is eq. 2,

    p_m = P_tx * beta(d) * G(theta, phi) * h_m,

with the large-scale gain beta of eq. 3 (3GPP TR 36.814 macro NLoS, 128.1 + 37.6 log10 d[km]),
the 3GPP sector antenna of eq. 4 (TR 38.901 element pattern times an 8-element vertical array
with 10 degrees electrical downtilt) and Rayleigh fading h ~ Exp(1) in power. A UGV is served
by the cell of largest mean power; its SIR is eq. 1, p_I / sum_{m != I} p_m (global frequency
reuse, no noise unless ``noise_dbm`` is set).

Everything is an array program over leading batch axes: points shaped (..., P, 2) and sites
shaped (..., S, 2), so that the batched environment evaluates all UGVs of all environments in
one call.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from ugvbench.env.config import CommNavConfig

__all__ = ["RadioModel", "grid_axis", "grid_points", "sir_db"]


class RadioModel:
    """The radio constants of one :class:`CommNavConfig`, precomputed for fast evaluation.

    The element pattern of eq. 4 is ``G_elem = G_max - min(A_H + A_V, A_m)`` with
    ``A_H = min(12 (phi / phi_3dB)^2, A_m)`` and ``A_V = min(12 (theta - 90)^2 / theta_3dB^2, A_m)``
    (TR 38.901, with phi_3dB = theta_3dB = 65 deg, A_m = SLA_V = 30 dB). As both attenuations
    are non-negative, the inner caps never bind once the sum is capped, so the hot path evaluates
    ``min(12 (phi^2 + (theta - 90)^2) / 65^2, 30)``: the same values, fewer array operations.
    """

    def __init__(self, config: CommNavConfig) -> None:
        c = config
        self.config = c
        az = np.deg2rad(np.asarray(c.site_azimuths_deg, dtype=np.float64))
        #: Fixed site positions (km), shaped (n_fixed, 2).
        self.fixed_sites = c.site_ring_radius * np.stack([np.cos(az), np.sin(az)], axis=-1)
        self.boresights = np.deg2rad(np.asarray(c.sector_boresights_deg, dtype=np.float64))
        self.n_sectors = len(c.sector_boresights_deg)
        self.dh_km = (c.bs_height_m - c.ugv_height_m) / 1000.0
        self.noise_mw = None if c.noise_dbm is None else 10.0 ** (c.noise_dbm / 10.0)
        self._k_att = 12.0 / np.deg2rad(c.element_hpbw_deg) ** 2  # 12 (x / 65 deg)^2, x in rad
        self._cos_tilt = np.cos(np.deg2rad(90.0 + c.downtilt_deg))
        self._half_phase = np.pi * c.array_spacing_wavelengths  # half the inter-element phase
        # P_tx * beta0 * 10^(G_max / 10) / N in mW (d in km); d^-gamma = (d^2)^(-gamma / 2)
        self._link_scale = 10.0 ** (
            (c.tx_power_dbm - c.pathloss_db_at_1km + c.element_max_gain_db) / 10.0
        ) / float(c.array_elements)
        self._half_gamma = -0.5 * c.pathloss_exponent
        self._db_to_ln = np.log(10.0) / 10.0
        self._min_d2 = c.min_distance_km**2
        # cell_powers works in the log domain: ln p = ln(link) - ln(10) / 10 * A(theta, phi).
        # Angles are scaled by sqrt(ln(10) / 10 * 12 / 65^2), so that a squared scaled angle is
        # its attenuation in nepers; boresights are wrapped to (-pi, pi] so that |az - b| < 2 pi.
        self._ang_scale = np.sqrt(self._db_to_ln * self._k_att)
        wrapped = np.arctan2(np.sin(self.boresights), np.cos(self.boresights))
        bores = np.where(np.abs(self.boresights) > np.pi, wrapped, self.boresights)
        self._bores_scaled = self._ang_scale * bores
        self._turn_scaled = self._ang_scale * 2.0 * np.pi
        self._cap_ln = self._db_to_ln * c.element_max_atten_db

    # --- eq. 4: the sector antenna -----------------------------------------------------------
    def _array_sum_sq(self, cos_theta: np.ndarray) -> np.ndarray:
        """|sum_n exp(j pi n (cos tilt - cos theta))|^2 for the vertical ULA (N times the AF).

        In closed form, (sin(N x / 2) / sin(x / 2))^2, whose limit at x = 0 is N^2. Adding
        1e-300 to x / 2 changes no representable non-zero value (it is below their ulp) and
        turns the exact zero into that limit, with no branch.
        """
        n = float(self.config.array_elements)
        half = self._half_phase * (self._cos_tilt - cos_theta) + 1e-300
        ratio = np.sin(n * half) / np.sin(half)
        return ratio * ratio

    def antenna_gain_db(self, phi: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
        """Sector antenna gain G (eq. 4) in dBi: element pattern plus 10 log10 of the array factor.

        ``phi``: azimuth off boresight in radians (any range); ``theta_deg``: zenith angle in
        degrees (90 is the horizon, above 90 below it). The two broadcast. Peak about 16.76 dBi.
        This is the readable form of the pattern that :meth:`cell_powers` evaluates fused.
        """
        c = self.config
        phi = np.arctan2(np.sin(phi), np.cos(phi))  # wrap to (-pi, pi]
        theta = np.deg2rad(theta_deg)
        a_h = np.minimum(self._k_att * phi**2, c.element_max_atten_db)
        a_v = np.minimum(self._k_att * (theta - np.pi / 2) ** 2, c.element_max_atten_db)
        g_elem = c.element_max_gain_db - np.minimum(a_h + a_v, c.element_max_atten_db)
        af = self._array_sum_sq(np.cos(theta)) / c.array_elements
        return g_elem + 10.0 * np.log10(np.maximum(af, 1e-30))

    # --- eq. 2-4: mean received power --------------------------------------------------------
    def cell_powers(self, z: np.ndarray, sector_axis: int) -> np.ndarray:
        """Mean received power (mW) of every sector over complex link vectors ``z`` (eq. 2-4).

        ``z`` holds, for each (point, site) link, ``point - site`` as ``x + 1j y`` in km, in any
        layout. The result has the sectors on a new axis at ``sector_axis``. Evaluated in the
        log domain, one exponential per cell:
        ``ln p = ln(P_tx beta0 G_max / N) - gamma / 2 ln max(d^2, d_min^2) + ln AF'(theta)
        - ln(10) / 10 min(12 (phi^2 + (theta - 90)^2) / 65^2, 30)``, with ``AF'`` the array sum
        of :meth:`_array_sum_sq`; the cap is a maximum of two per-link exponents. The
        horizontal distance is floored at 1e-150 km: that changes no distance but 0, where the
        elevation is then arctan2's limit, with no branch.
        """
        dh = self.dh_km
        r = np.abs(z)
        np.maximum(r, 1e-150, out=r)
        d2 = r * r
        d2 += dh * dh  # squared 3-D distance
        # array factor (eq. 4): x / 2 = pi s (cos tilt - cos theta), cos theta = -dh / d
        half = np.sqrt(d2)
        np.divide(self._half_phase * dh, half, out=half)
        half += self._half_phase * self._cos_tilt
        half += 1e-300  # see _array_sum_sq
        ratio = np.sin(half * float(self.config.array_elements))
        ratio /= np.sin(half, out=half)
        ratio *= ratio
        ratio *= self._link_scale
        # ln of the link gain: eq. 3 with the distance floor, times the array factor
        link = np.log(np.maximum(d2, self._min_d2, out=d2), out=d2)
        link *= self._half_gamma
        link += np.log(ratio, out=ratio)
        # elevation theta - 90 deg = arctan(dh / r); its scaled square is A_V in nepers
        elev = np.arctan(np.divide(dh, r, out=r), out=r)
        elev *= elev
        elev *= self._ang_scale * self._ang_scale
        capped = link - self._cap_ln  # ln p where the 30 dB cap binds
        link -= elev  # ln p on boresight of the azimuth
        # per cell: scaled |azimuth off boresight|, wrapped to [0, pi]
        axis = sector_axis % (z.ndim + 1)
        new = (slice(None),) * axis + (None,)
        shape = [1] * (z.ndim + 1)
        shape[axis] = self.n_sectors
        az = np.arctan2(z.imag, z.real)
        az *= self._ang_scale
        off = az[new] - self._bores_scaled.reshape(shape)
        np.abs(off, out=off)
        np.minimum(off, self._turn_scaled - off, out=off)
        off *= off
        np.subtract(link[new], off, out=off)
        np.maximum(off, capped[new], out=off)
        return np.exp(off, out=off)

    def mean_power_mw(self, points: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """Mean received power (mW) of every cell at every point, without fading (eq. 2-4).

        ``points``: (..., P, 2) km; ``sites``: (..., S, 2) km, all sites in order (mobile first).
        Returns (..., P, S * n_sectors), cells ordered site-major.
        """
        zp = points[..., 0] + 1j * points[..., 1]
        zs = sites[..., 0] + 1j * sites[..., 1]
        power = self.cell_powers(zp[..., :, None] - zs[..., None, :], sector_axis=-1)
        return power.reshape(*power.shape[:-2], -1)

    def mean_power_dbm(self, points: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """:meth:`mean_power_mw` in dBm."""
        return 10.0 * np.log10(self.mean_power_mw(points, sites))

    # --- eq. 1 -------------------------------------------------------------------------------
    def sir_db(
        self, mean_mw: np.ndarray, fading: np.ndarray | None = None, axis: int = -1
    ) -> np.ndarray:
        """SIR (eq. 1) in dB from mean cell powers in mW and fading gains, cells along ``axis``.

        The serving cell is the one of largest mean power (association uses unfaded power);
        interference is every other cell, faded. With ``noise_dbm`` set this is the SINR.
        """
        serving = np.max(mean_mw, axis=axis)
        if fading is None:
            return self.sir_from_powers(serving, mean_mw.sum(axis=axis))
        index = np.expand_dims(np.argmax(mean_mw, axis=axis), axis)
        serving = serving * np.take_along_axis(fading, index, axis=axis).squeeze(axis)
        return self.sir_from_powers(serving, (mean_mw * fading).sum(axis=axis))

    def sir_from_powers(self, serving_mw: np.ndarray, total_mw: np.ndarray) -> np.ndarray:
        """SIR (eq. 1) in dB from the serving cell's power and the total over all cells (mW).

        Interference is ``total - serving``, plus the noise where ``noise_dbm`` is set.
        """
        interference = total_mw - serving_mw
        if self.noise_mw is not None:
            interference += self.noise_mw
        np.maximum(interference, 1e-300, out=interference)
        sir = np.divide(serving_mw, interference, out=interference)
        np.log10(sir, out=sir)
        sir *= 10.0
        return sir

    def site_positions(self, bs_pos: np.ndarray) -> np.ndarray:
        """All site positions (..., S, 2) given the mobile BS positions (..., W, 2)."""
        fixed = np.broadcast_to(self.fixed_sites, (*bs_pos.shape[:-2], *self.fixed_sites.shape))
        return np.concatenate([bs_pos, fixed], axis=-2)

    def sir_at(
        self,
        points: np.ndarray,
        bs_pos: np.ndarray,
        fading: np.ndarray | None = None,
    ) -> np.ndarray:
        """SIR (dB) at ``points`` (..., P, 2) with mobile BSs at ``bs_pos`` (..., W, 2)."""
        return self.sir_db(self.mean_power_mw(points, self.site_positions(bs_pos)), fading)


@lru_cache(maxsize=1)
def _default_model() -> RadioModel:
    return RadioModel(CommNavConfig())


def sir_db(
    points: np.ndarray | Sequence[Sequence[float]],
    mobile_bs: Sequence[float] | np.ndarray = (0.0, 0.0),
    fading: bool = False,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """SIR in dB at ``points`` shaped (n, 2) in arena units (km), with the default radio model.

    Mean SIR (no fading) by default; with ``fading=True`` one Rayleigh draw per point and cell
    from ``rng`` (a :class:`numpy.random.Generator`, required). Worked values (SPEC 3), mobile
    BS at the centre: 4.33 dB at (0.3, 0), 3.01 dB at (-0.5, -0.5).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[-1] != 2:
        raise ValueError(f"points: expected an array shaped (n, 2), got shape {pts.shape}")
    bs = np.asarray(mobile_bs, dtype=np.float64).reshape(1, 2)
    model = _default_model()
    fade = None
    if fading:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(
                "rng: fading=True needs a numpy Generator, e.g. np.random.default_rng(0)"
            )
        fade = rng.exponential(1.0, size=(pts.shape[0], model.config.n_cells))
    return model.sir_at(pts, bs, fade)


def grid_axis(n: int, half: float = 1.0) -> np.ndarray:
    """Centres of ``n`` equal cells covering ``[-half, half]`` (km), ascending, shaped (n,)."""
    if int(n) < 2:
        raise ValueError(f"n: a grid needs at least 2 points per side, got {n}")
    n = int(n)
    return -half + (np.arange(n) + 0.5) * (2.0 * half / n)


def grid_points(n: int, half: float) -> np.ndarray:
    """The (n * n, 2) points of the grid, row-major in y: point ``i * n + j`` is (x[j], y[i])."""
    ax = grid_axis(n, half)
    gx, gy = np.meshgrid(ax, ax)
    return np.stack([gx.ravel(), gy.ravel()], axis=-1)

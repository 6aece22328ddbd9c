"""Validated configuration of the CommNav environment (SPEC sections 1-5).

Every constant that shapes the environment is a field of :class:`CommNavConfig`, declared as
every method's config field is (:func:`ugvbench.fields.sourced`): its default, its source, a
one-line doc and its bounds. The source tags are the legend of :data:`ugvbench.fields.SOURCES`:
``[P ...]`` the GA-MADDPG paper, ``[M]`` mpe2, ``[S]`` the SNARM radio-map code, ``[3]`` 3GPP,
``[C]`` our own choice, documented in ``docs/environment.md``.

A scenario is a named set of overrides (:data:`SCENARIOS`); :func:`scenario_config` builds the
validated config of one, plus any field overrides. Bad values raise :class:`ConfigError`, whose
message names the field and what is allowed.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from ugvbench.fields import as_tuples, sourced
from ugvbench.fields import fields_markdown as _fields_markdown

__all__ = [
    "REWARD_DEFAULTS",
    "REWARD_VERSION",
    "SCENARIOS",
    "CommNavConfig",
    "ConfigError",
    "fields_markdown",
    "scenario_config",
]

#: The reward version a config gets when it names none (SPEC 5).
REWARD_VERSION = 2
#: The reward constants of each version (SPEC 5; docs/environment.md, "Reward versions"): a
#: config takes its version's value for every one of these fields it does not set itself.
#: Version 1 is the reward of the first paper-scale bundle (``results/paper-v1``); version 2
#: makes reaching the targets the best thing to do, calibrated against the reference policies.
REWARD_DEFAULTS: dict[int, dict[str, float]] = {
    1: {
        "w_comm": 1.0,
        "w_dist": 1.0,
        "w_coll": 1.0,
        "w_bound": 1.0,
        "sir_clip_low_db": -10.0,
        "sir_clip_high_db": 20.0,
        "sir_scale_db": 10.0,
    },
    2: {
        "w_comm": 0.5,
        "w_dist": 1.0,
        "w_coll": 1.0,
        "w_bound": 1.0,
        "sir_clip_low_db": 0.0,
        "sir_clip_high_db": 10.0,
        "sir_scale_db": 10.0,
    },
}


class ConfigError(ValueError):
    """An invalid environment configuration; the message names the field and the fix."""


#: A config field: default, source, doc, bounds (:func:`ugvbench.fields.sourced`).
_f = sourced


class CommNavConfig(BaseModel):
    """All constants of one CommNav scenario. Units: 1 arena unit = 1 km [P 4.1]."""

    # strict: no coercion ("8" for an int, "yes" for a bool); finite numbers only, within
    # physical bounds far wider than any scenario's (an overflow is a typo, never a setting).
    # Arrays from TOML or JSON are read as tuples by scenario_config.
    model_config = ConfigDict(
        extra="forbid", frozen=True, validate_default=True, strict=True, allow_inf_nan=False
    )

    # --- entities (SPEC 2) -------------------------------------------------------------------
    scenario: str = _f("main", "[C]", "Name of the scenario these values came from.")
    n_ugvs: int = _f(3, "[P 4.1]", "Number of UGV agents M.", ge=1, le=16)
    n_bs: int = _f(
        1, "[P 4.1]", "Number of mobile base-station agents W (radio sites).", ge=0, le=8
    )
    n_targets: int = _f(3, "[P 4.1]", "Number of target points.", ge=0, le=16)
    n_obstacles: int = _f(5, "[P 4.1]", "Number of immovable obstacles.", ge=0, le=32)
    mobile_bs: bool = _f(
        True,
        "[P 4.4.2]",
        "False is the fixed-BS ablation: BS agents stay agents but never move from bs_start.",
    )
    continuous_actions: bool = _f(
        True, "[M]", "Continuous 2-D force actions in [-1, 1]^2; False gives 5 discrete moves."
    )
    max_steps: int = _f(25, "[P Table 1]", "Steps per episode, then truncation.", ge=1, le=10_000)
    ugv_radius: float = _f(0.05, "[C]", "UGV radius (km).", gt=0)
    bs_radius: float = _f(0.05, "[C]", "Mobile BS vehicle radius (km).", gt=0)
    obstacle_radius: float = _f(0.10, "[C]", "Obstacle radius (km).", gt=0)
    target_radius: float = _f(0.05, "[C]", "Target radius (km); targets do not collide.", gt=0)
    arena_half: float = _f(1.0, "[P 4.1]", "Arena is [-a, a]^2; 2 x 2 km^2.", gt=0, le=1_000)
    spawn_half: float = _f(
        0.9, "[P 4.1, M]", "Reset draws positions uniform in [-s, s]^2.", gt=0, le=1_000
    )
    bs_start: tuple[tuple[float, float], ...] = _f(
        ((0.0, 0.0),), "[P 2.5]", "Start position of each mobile BS (one pair per BS)."
    )

    # --- physics (SPEC 1) --------------------------------------------------------------------
    dt: float = _f(0.1, "[M]", "Integration time step.", gt=0, le=10)
    damping: float = _f(0.25, "[M]", "Velocity damping per step.", ge=0, lt=1)
    mass: float = _f(1.0, "[M]", "Mass of every vehicle.", gt=0, le=1e6)
    contact_force: float = _f(100.0, "[M]", "Soft contact force scale.", ge=0, le=1e6)
    contact_margin: float = _f(1e-3, "[M]", "Soft contact margin.", gt=0)
    sensitivity: float = _f(5.0, "[M]", "Force per unit action (mpe2's sensitivity).", gt=0, le=1e6)
    max_speed: float | None = _f(
        None, "[M]", "Optional speed clip; None means no clip.", gt=0, le=1e6
    )

    # --- radio model (SPEC 3) ----------------------------------------------------------------
    radio: bool = _f(True, "[P 2.3]", "Compute SIR; False zeroes SIR in observations and reward.")
    site_ring_radius: float = _f(
        0.6667, "[S]", "Radius of the ring of fixed sites (km).", ge=0, le=1_000
    )
    site_azimuths_deg: tuple[float, ...] = _f(
        (30.0, 90.0, 150.0, 210.0, 270.0, 330.0), "[S]", "Azimuths of the fixed sites (deg)."
    )
    sector_boresights_deg: tuple[float, ...] = _f(
        (-120.0, 0.0, 120.0), "[S, P 4.1]", "Sector boresights from +x (deg); 3 cells per site."
    )
    bs_height_m: float = _f(25.0, "[S, C]", "Antenna height of every site (m).", ge=0, le=10_000)
    ugv_height_m: float = _f(0.0, "[P 4.1]", "UGV antenna height (m).", ge=0, le=10_000)
    tx_power_dbm: float = _f(20.0, "[P 4.1]", "Transmit power per cell (dBm).", ge=-100, le=100)
    pathloss_db_at_1km: float = _f(
        128.1,
        "[3] TR 36.814",
        "Path loss at d0 = 1 km, so beta0 = -128.1 dB (eq. 3).",
        ge=0,
        le=300,
    )
    pathloss_exponent: float = _f(
        3.76, "[3] TR 36.814", "Path-loss exponent gamma (eq. 3).", gt=0, le=10
    )
    min_distance_km: float = _f(0.035, "[3]", "Floor on the 3-D link distance (km).", gt=0)
    element_max_gain_db: float = _f(
        8.0, "[3] TR 38.901", "Antenna element peak gain (dBi).", ge=-100, le=100
    )
    element_hpbw_deg: float = _f(65.0, "[3] TR 38.901", "Element 3 dB beamwidth (deg).", gt=0)
    element_max_atten_db: float = _f(
        30.0, "[3] TR 38.901", "Element attenuation cap (dB).", gt=0, le=300
    )
    array_elements: int = _f(
        8, "[S]", "Elements of the vertical uniform linear array.", ge=1, le=64
    )
    array_spacing_wavelengths: float = _f(0.5, "[S]", "Element spacing (wavelengths).", gt=0)
    downtilt_deg: float = _f(10.0, "[S]", "Electrical downtilt (deg).", ge=-90, le=90)
    fading: Literal["rayleigh", "none"] = _f(
        "rayleigh", "[S, P eq. 2]", "Small-scale fading: Rayleigh power gain ~ Exp(1), or none."
    )
    noise_dbm: float | None = _f(
        None,
        "[P 4.1]",
        "Noise power (dBm); None gives SIR (eq. 1), -65 gives SINR.",
        ge=-300,
        le=100,
    )
    outage_db: float = _f(0.0, "[P 4.1]", "Outage threshold on SIR (dB).", ge=-100, le=100)

    # --- reward and metrics (SPEC 5, 6) -----------------------------------------------------
    reward_version: Literal[1, 2] = _f(
        REWARD_VERSION,
        "[C]",
        "Reward version (SPEC 5): 1 is the first bundle's (UGVs alone bounded), 2 the default; "
        "it sets the defaults of the weights and the SIR clip (REWARD_DEFAULTS).",
    )
    w_comm: float = _f(
        0.5, "[C]", "Weight of the communication term (eq. 6); version 1: 1.", ge=-1e6, le=1e6
    )
    w_dist: float = _f(1.0, "[C]", "Weight of the distance term (eq. 6-7).", ge=-1e6, le=1e6)
    w_coll: float = _f(1.0, "[C]", "Weight of the collision term (eq. 8).", ge=-1e6, le=1e6)
    w_bound: float = _f(1.0, "[C, M]", "Weight of simple_tag's boundary penalty.", ge=-1e6, le=1e6)
    sir_clip_low_db: float = _f(
        0.0,
        "[C, P 4.1]",
        "SIR clipped below at this value in q_u (dB): the outage threshold; version 1: -10.",
        ge=-100,
        le=100,
    )
    sir_clip_high_db: float = _f(
        10.0,
        "[C]",
        "SIR clipped above at this value in q_u (dB): no gain beyond; version 1: 20.",
        ge=-100,
        le=100,
    )
    sir_scale_db: float = _f(
        10.0,
        "[C]",
        "q_u = (clip(SIR_dB) - sir_clip_high_db) / sir_scale_db; version 1: clip(SIR_dB) / it.",
        gt=0,
    )
    boundary_start: float = _f(
        0.9, "[M]", "Boundary penalty starts past this |coordinate|.", ge=0, le=1_000
    )
    cover_radius: float = _f(0.1, "[M]", "A target is covered when a UGV is this close.", gt=0)

    @property
    def n_vehicles(self) -> int:
        """UGVs plus mobile BSs: the entities that act."""
        return self.n_ugvs + self.n_bs

    @property
    def n_sites(self) -> int:
        """Radio sites: one per mobile BS plus the fixed ring."""
        return self.n_bs + len(self.site_azimuths_deg)

    @property
    def n_cells(self) -> int:
        """Cells (sectors) over all sites: 21 in the paper."""
        return self.n_sites * len(self.sector_boresights_deg)

    @model_validator(mode="before")
    @classmethod
    def _version_defaults(cls, values: Any) -> Any:
        """The reward constants a config does not set are its version's (REWARD_DEFAULTS)."""
        if not isinstance(values, dict):
            return values
        version = values.get("reward_version", REWARD_VERSION)
        defaults = REWARD_DEFAULTS.get(version) if isinstance(version, int) else None
        if defaults is None:  # not a version: the field's own check names it
            return values
        return {**defaults, **values}

    def comm_quality(self, sir_db: np.ndarray) -> np.ndarray:
        """Each UGV's weighted comm term ``w_comm * q_u`` (SPEC 5, eq. 6) from its SIR in dB
        (the core computes the same in place): ``clip(SIR_dB, low, high) / sir_scale_db`` in
        version 1, the shortfall ``(clip(SIR_dB, low, high) - high) / sir_scale_db`` in 2."""
        q = np.clip(sir_db, self.sir_clip_low_db, self.sir_clip_high_db)
        if self.reward_version >= 2 and self.radio:
            q = q - self.sir_clip_high_db
        return (self.w_comm / self.sir_scale_db) * q

    @property
    def bounded_vehicles(self) -> int:
        """Vehicles under the boundary term: the UGVs (version 1), every vehicle (2)."""
        return self.n_ugvs if self.reward_version == 1 else self.n_vehicles

    @model_validator(mode="after")
    def _check_geometry(self) -> CommNavConfig:
        if len(self.bs_start) != self.n_bs:
            raise ValueError(
                f"bs_start has {len(self.bs_start)} positions but n_bs is {self.n_bs}; "
                "give one (x, y) pair per mobile BS"
            )
        for x, y in self.bs_start:
            if max(abs(x), abs(y)) > self.arena_half:
                raise ValueError(f"bs_start ({x}, {y}) lies outside the arena [-a, a]^2")
        if self.spawn_half > self.arena_half:
            raise ValueError(
                f"spawn_half {self.spawn_half} exceeds arena_half {self.arena_half}; "
                "entities must spawn inside the arena"
            )
        radii = {
            "ugv_radius": self.ugv_radius,
            "bs_radius": self.bs_radius,
            "obstacle_radius": self.obstacle_radius,
            "target_radius": self.target_radius,
        }
        for name, r in radii.items():
            if 2 * r >= 2 * self.spawn_half:
                raise ValueError(
                    f"{name} {r} cannot fit: its diameter must be below the spawn square's "
                    f"side 2 * spawn_half = {2 * self.spawn_half}"
                )
        area = math.pi * (
            self.n_ugvs * self.ugv_radius**2
            + self.n_bs * self.bs_radius**2
            + self.n_obstacles * self.obstacle_radius**2
        )
        if area > 0.5 * (2 * self.spawn_half) ** 2:
            raise ValueError(
                f"the colliding entities cover {area:.2f} km^2, more than half the spawn "
                "square; lower the radii or the counts (ugv_radius, obstacle_radius, n_obstacles)"
            )
        if self.sir_clip_low_db >= self.sir_clip_high_db:
            raise ValueError("sir_clip_low_db must be below sir_clip_high_db")
        if not self.sector_boresights_deg:
            raise ValueError("sector_boresights_deg needs at least one sector")
        if self.radio and self.n_sites == 0:
            raise ValueError("radio needs at least one site: set n_bs >= 1 or site_azimuths_deg")
        return self


#: Named scenarios of SPEC section 2: overrides of the defaults of :class:`CommNavConfig`.
SCENARIOS: dict[str, dict[str, Any]] = {
    "main": {"n_ugvs": 3, "n_bs": 1, "n_targets": 3, "n_obstacles": 5},  # [P 4.1]
    "generalisation-1": {"n_ugvs": 4, "n_bs": 1, "n_targets": 4, "n_obstacles": 7},  # [P 4.4.1]
    "generalisation-2": {"n_ugvs": 2, "n_bs": 1, "n_targets": 2, "n_obstacles": 3},  # [P 4.4.1]
}


def _describe(err: ValidationError) -> str:
    parts = []
    for e in err.errors():
        field = ".".join(str(x) for x in e["loc"]) or "config"
        msg = e["msg"].removeprefix("Value error, ")  # a check across fields names them
        if e["type"] == "extra_forbidden":
            msg = "unknown field; see `CommNavConfig.model_fields` for the allowed names"
        elif e["loc"] and e["type"] != "value_error":
            msg += f", got {e['input']!r}"
        parts.append(f"{field}: {msg}")
    return "; ".join(parts)


def scenario_config(scenario: str = "main", **overrides: Any) -> CommNavConfig:
    """Validated config of a named scenario (SPEC 2), with field ``overrides`` applied.

    Raises :class:`ConfigError` naming the field for an unknown scenario, a misspelt field or a
    value out of range.
    """
    if scenario not in SCENARIOS:
        raise ConfigError(
            f"scenario: unknown scenario {scenario!r}; choose one of {sorted(SCENARIOS)}"
        )
    overrides = {k: as_tuples(v) for k, v in overrides.items()}
    values: dict[str, Any] = {"scenario": scenario, **SCENARIOS[scenario], **overrides}
    n_bs = overrides.get("n_bs")
    if isinstance(n_bs, int) and not isinstance(n_bs, bool) and "bs_start" not in overrides:
        values["bs_start"] = _default_bs_start(min(n_bs, 8))
    try:
        return CommNavConfig(**values)
    except ValidationError as err:
        raise ConfigError(_describe(err)) from None
    except TypeError as err:  # pragma: no cover - defensive: pydantic wraps most
        raise ConfigError(str(err)) from None


def _default_bs_start(n_bs: int) -> tuple[tuple[float, float], ...]:
    """Mobile BSs start at the centre [P 2.5]; several are spread on a small circle [C]."""
    if n_bs <= 1:
        return ((0.0, 0.0),) * max(n_bs, 0)
    return tuple(
        (
            round(0.2 * math.cos(2 * math.pi * i / n_bs), 6),
            round(0.2 * math.sin(2 * math.pi * i / n_bs), 6),
        )
        for i in range(n_bs)
    )


def fields_markdown() -> str:
    """A Markdown table of every config field: name, default, bounds, source, meaning (for
    docs/environment.md; :func:`ugvbench.fields.fields_markdown`)."""
    return _fields_markdown(CommNavConfig)

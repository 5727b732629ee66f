"""Configuration of a multi-UAV network (MUN) scenario.

:class:`MUNConfig` is a frozen dataclass whose defaults are the paper's Table I.
Every field is validated on construction, so ``dataclasses.replace`` validates too.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar, Dict, List, Optional, Sequence, Tuple

import yaml

from sb3_mun.common.files import PathLike, atomic_write_text
from sb3_mun.common.radio_tables import check as check_radio_table

RB_MODELS = ("full_load", "random")
#: the radio channels (``MUNConfig.channel``): the paper's, Al-Hourani et al.'s and TR 36.777's
#: aerial models (docs/model.md, "Channels")
CHANNELS = ("paper", "al_hourani", "3gpp_uma_av", "3gpp_umi_av", "3gpp_rma_av", "radio_map")
#: where a radio map's users stand (``MUNConfig.radio_map_users``): in street cells (outside
#: every building footprint), or anywhere (indoors too, with the ray tracer's gain there)
RADIO_MAP_USERS = ("streets", "anywhere")
#: building-entry loss of 3GPP TR 38.901 Table 7.4.3-1's low-loss O2I model at 2 GHz (dB):
#: 5 - 10 log10(0.3 10^(-L_glass/10) + 0.7 10^(-L_concrete/10)), L_glass = 2 + 0.2 f,
#: L_concrete = 5 + 4 f, f = 2 GHz (the indoor term 0.5 d_in left out)
TR38901_LOW_LOSS_O2I_DB = 11.8
#: Al-Hourani, Kandeepan and Lardner (IEEE WCL 3(6), 2014): each environment's
#: ``(a, b, eta_LoS dB, eta_NLoS dB)`` (``MUNConfig.channel_env``)
AL_HOURANI_ENVS = {
    "suburban": (4.88, 0.43, 0.1, 21.0),
    "urban": (9.61, 0.16, 1.0, 20.0),
    "dense_urban": (12.08, 0.11, 1.6, 23.0),
    "high_rise": (27.23, 0.08, 2.3, 34.0),
}
#: ``MUNConfig.channel_form``: the mean loss in dB of a link, or each link LoS or NLoS drawn
#: with its LoS probability
CHANNEL_FORMS = ("expected", "sampled")
#: UAV altitudes the aerial rows of 3GPP TR 36.777 Annex B cover, ``(low, high]`` (m); below
#: them the report refers to TR 38.901's terrestrial models, not implemented here
TR36777_ALTITUDES_M = {"3gpp_uma_av": (22.5, 300.0), "3gpp_umi_av": (22.5, 300.0), "3gpp_rma_av": (10.0, 300.0)}
#: largest horizontal distance of their path-loss rows (m)
TR36777_MAX_D2D_M = {"3gpp_uma_av": 4000.0, "3gpp_umi_av": 4000.0, "3gpp_rma_av": 10000.0}
REWARD_MODES = ("heatmap", "non_hm")
#: what each UAV observes: the paper's whole-area state, or a window centred on the UAV
OBSERVATIONS = ("grid", "local")

#: the UD family names ``MUNConfig.ud_family`` accepts, in the order they were registered: each
#: :func:`sb3_mun.uds.registry.register` adds its family's name (``import sb3_mun`` loads the
#: registry, so every family of :data:`sb3_mun.uds.registry.FAMILIES` is here before a
#: ``MUNConfig`` is built); this module imports nothing of :mod:`sb3_mun.uds`
UD_FAMILY_NAMES: List[str] = []
#: heatmap pixels per grid cell when ``heatmap_n`` follows the grid (the paper's pitch:
#: 100 pixels over 10 cells, i.e. 10 m with 100 m cells)
HEATMAP_PX_PER_CELL = 10
#: moves per cell of the area's side when ``episode_steps`` follows the grid (the paper's
#: 30 moves on a side of 10 cells)
STEPS_PER_CELL = 3
#: the fields that follow the grid when not given: field -> (per cell of side, offset)
GRID_FIELDS = {"heatmap_n": (HEATMAP_PX_PER_CELL, 1), "episode_steps": (STEPS_PER_CELL, 0)}


class FromGrid(int):
    """A field value that :class:`MUNConfig` derived from the grid (not given).

    It behaves as the int it is; ``dataclasses.replace`` hands it back to the constructor,
    which derives it again from the new grid, and :meth:`MUNConfig.to_dict` writes it as
    ``None`` so that a saved configuration keeps following its grid.
    """

    def __repr__(self) -> str:
        return int.__repr__(self)

    def __reduce__(self):
        return (FromGrid, (int(self),))

def run_eval_pool(run_config: Dict[str, Any]) -> str:
    """The pool a training run's evaluations used (and picked ``best_model.zip`` on).

    :param run_config: the run's ``config.yaml`` content
    :return: its ``eval_pool`` (``"val"``, ``"test"``, or ``"stream-val"`` for the general policy)
    :raises ValueError: the config records no ``eval_pool``
    """
    if "eval_pool" not in run_config:
        raise ValueError("the run's config.yaml records no eval_pool (the pool its evaluations used)")
    return run_config["eval_pool"]


#: presets whose runs train on the broad UD stream (a fresh UD every episode, UAV counts from
#: the hyperparameters' ``n_uavs``) instead of the paper's fixed pools
STREAM_PRESETS = ("general",)


def on_stream(settings: Optional[Sequence[str]]) -> bool:
    """Whether presets train on the broad UD stream (:data:`STREAM_PRESETS`).

    :param settings: preset names (of a run, or the ``settings`` its ``config.yaml`` records)
    """
    return list(settings or []) == list(STREAM_PRESETS)


def trained_on_stream(run_config: Dict[str, Any]) -> bool:
    """Whether a run (its ``config.yaml`` content) trained on the broad UD stream.

    :param run_config: the run's ``config.yaml`` content
    """
    return on_stream(run_config.get("settings"))


def _one_of(value: Any, choices) -> bool:
    """Whether ``value`` is a text among ``choices`` (any other type is not)."""
    return isinstance(value, str) and value in choices


@dataclass(frozen=True)
class MUNConfig:
    """A MUN scenario: area, UAVs, radio, users, heatmap, episode and reward.

    Defaults are the paper's Table I (setting 1). Lengths are in meters, angles in
    degrees, powers in dBm/Hz, rates in bit/s.

    :param grid_cells: cells per side of the square area; UAVs sit on the
        ``(grid_cells + 1)^2`` intersections, so the state grid is ``M = grid_cells + 1``
    :param cell_m: side of one grid cell (m)
    :param n_uavs: number of UAVs ``I``
    :param altitude_m: UAV altitude ``H`` (m), the same for every UAV
    :param aperture_deg: antenna aperture ``theta`` (degrees); coverage radius is
        ``H * tan(theta / 2)``
    :param carrier_mhz: carrier frequency (MHz), one for all resource blocks
    :param eta_db: excess path loss ``eta`` of the air-to-ground channel (dB)
    :param tx_psd_dbm_hz: UAV transmit power spectral density (dBm/Hz)
    :param noise_psd_dbm_hz: noise power spectral density (dBm/Hz)
    :param rb_bandwidth_hz: bandwidth of one OFDMA resource block ``W_RB`` (Hz)
    :param n_rb: resource blocks per UAV
    :param r_min_bps: minimum throughput of a served user (bit/s)
    :param rb_model: ``"full_load"`` (every covering UAV interferes on every RB) or
        ``"random"`` (the paper's random RB assignment, interference only on used RBs)
    :param channel: the path-loss model, a name of :data:`CHANNELS`: ``"paper"`` (free-space
        loss plus ``eta_db``, always line of sight), ``"al_hourani"`` (Al-Hourani et al. 2014,
        in ``channel_env``), ``"3gpp_uma_av"``, ``"3gpp_umi_av"``, ``"3gpp_rma_av"`` (TR 36.777
        Annex B, for ``altitude_m`` in their height ranges, :data:`TR36777_ALTITUDES_M`),
        ``"radio_map"`` (a ray-traced table of path gains over a real city, ``radio_map``)
    :param radio_map: with ``channel="radio_map"``: a committed table's scene (``"munich"``,
        ``"etoile"``, ``"florence"``; the table at ``altitude_m``) or the path of an ``.npz``
        (:mod:`sb3_mun.core.radio_map`); ``None`` with the other channels
    :param radio_map_users: with ``channel="radio_map"``: where the UDs' users stand,
        ``"streets"`` (every user in a ground cell outside the building footprints, moved
        there from where the family put it) or ``"anywhere"`` (indoors too)
    :param indoor_loss_db: with ``channel="radio_map"``: a penetration loss added to the
        ray-traced loss of a user in a ground cell touching a building footprint (dB; default
        :data:`TR38901_LOW_LOSS_O2I_DB`, 3GPP TR 38.901's low-loss building entry at 2 GHz);
        no user stands there with ``radio_map_users="streets"``
    :param channel_env: the Al-Hourani environment, a name of :data:`AL_HOURANI_ENVS`
        (``"suburban"``, ``"urban"``, ``"dense_urban"``, ``"high_rise"``); required with
        ``channel="al_hourani"``, ``None`` with the others
    :param channel_form: ``"expected"`` (a link's loss is its mean in dB over LoS and NLoS) or
        ``"sampled"`` (each link LoS or NLoS, drawn with its LoS probability; the 3GPP models
        also draw their shadow fading); ``"paper"`` is always line of sight: ``"expected"``
    :param shadowing_db: standard deviation of log-normal shadowing added to every link's loss
        (dB; 0: none); with a 3GPP model in the ``"sampled"`` form, 0 (the model draws its own)
    :param channel_seed: seed of the channel's random draws (sampled LoS, shadowing): a link's
        draw is a function of the seed and of the user's and the UAV's positions
    :param hotspot_sizes: users in each hot spot
    :param n_scattered: users scattered uniformly over the area
    :param hotspot_std_m: standard deviation of a hot spot's Gaussian (m)
    :param hotspot_min_sep_m: minimum distance between hot-spot centres (m)
    :param hotspot_margin_m: minimum distance of a hot-spot centre from the border (m)
    :param ud_family: the UD family of the scenario's pools, a name of
        :data:`sb3_mun.uds.registry.FAMILIES`: ``"paper_hotspots"`` (the paper's, shaped by the
        ``hotspot_*`` fields) or any other family, drawn with ``n_users`` users
    :param heatmap_n: heatmap pixels per side ``N``; ``N - 1`` must be a multiple of
        ``grid_cells`` so it can be downsampled onto the intersections. ``None`` (the
        default): it follows the grid, ``HEATMAP_PX_PER_CELL * grid_cells + 1`` (101 on the
        paper's grid)
    :param coh_r_m: cohesion radius of Algorithm 1 (m): a pixel counts the users within it
    :param broad_r: broadening radius of Algorithm 1 (pixels): half-width of the mean window
    :param heatmap_iters: broadening iterations of Algorithm 1
    :param episode_steps: moves per episode ``T``. ``None`` (the default): it follows the
        grid, ``STEPS_PER_CELL * grid_cells`` (the paper's 30 on its 10-cell side)
    :param observation: what each UAV observes: ``"grid"`` (the paper's state over the whole
        area, ``(3, M, M)``) or ``"local"`` (a ``(6, W, W)`` window centred on the UAV,
        ``W = 2 * local_radius + 1``, the same shape on every grid and fleet; see
        :mod:`sb3_mun.core.observation`)
    :param local_radius: intersections the ``"local"`` window reaches on each side of its UAV
        (10: the whole paper's grid from any intersection of it)
    :param coarse_cells: block side (intersections, odd) of the ``"local"`` window's coarse
        channels, which reach ``coarse_cells * local_radius`` intersections
    :param alpha1: reward weight of the UAV's own served users
    :param alpha2: reward weight of all served users (divided by ``I``)
    :param alpha3: reward weight of the heatmap density covered by all UAVs
    :param d_p: overlap penalty scale; ``p_max = d_p * U / I``
    :param reward_mode: ``"heatmap"`` (the paper's w/ HM) or ``"non_hm"`` (the ablation:
        user counts as state, no density term or penalty in the reward)
    """

    # area
    grid_cells: int = 10
    cell_m: float = 100.0
    # UAVs
    n_uavs: int = 3
    altitude_m: float = 350.0
    aperture_deg: float = 60.0
    # radio
    carrier_mhz: float = 2000.0
    eta_db: float = 1.0
    tx_psd_dbm_hz: float = -49.5
    noise_psd_dbm_hz: float = -174.0
    rb_bandwidth_hz: float = 180e3
    n_rb: int = 20
    r_min_bps: float = 250e3
    rb_model: str = "full_load"
    channel: str = "paper"
    channel_env: Optional[str] = None
    channel_form: str = "expected"
    shadowing_db: float = 0.0
    channel_seed: int = 0
    radio_map: Optional[str] = None
    radio_map_users: str = "streets"
    indoor_loss_db: float = TR38901_LOW_LOSS_O2I_DB
    # users
    hotspot_sizes: Tuple[int, ...] = (15, 35, 40)
    n_scattered: int = 10
    hotspot_std_m: float = 320.0
    hotspot_min_sep_m: float = 250.0
    hotspot_margin_m: float = 150.0
    ud_family: str = "paper_hotspots"
    # heatmap (Algorithm 1)
    heatmap_n: Optional[int] = None
    coh_r_m: float = 100.0
    broad_r: int = 5
    heatmap_iters: int = 3
    # episode
    episode_steps: Optional[int] = None
    # observation
    observation: str = "grid"
    local_radius: int = 10
    coarse_cells: int = 3
    # reward
    alpha1: float = 1.0
    alpha2: float = 0.5
    alpha3: float = 1.0
    d_p: float = 3.0
    reward_mode: str = "heatmap"

    PRESETS: ClassVar[Dict[str, Dict[str, Any]]] = {
        # hot-spot spread and separation calibrated so the K-means baseline serves what the
        # paper's K-means row reports (see scripts/calibrate_kmeans.py and the README)
        "setting1": dict(n_uavs=3, hotspot_sizes=(15, 35, 40), n_scattered=10,
                         hotspot_std_m=320.0, hotspot_min_sep_m=250.0),
        "setting2": dict(n_uavs=3, hotspot_sizes=(20, 20, 25, 25), n_scattered=10,
                         hotspot_std_m=270.0, hotspot_min_sep_m=400.0),
        "setting3": dict(n_uavs=5, hotspot_sizes=(25, 20, 30, 25), n_scattered=0,
                         hotspot_std_m=35.0, hotspot_min_sep_m=250.0),
        # the general policy's scenario: Table I's physics and grid, each UAV observing the
        # window centred on it (the same state on every grid and fleet); its UDs come from the
        # broad stream, its training flies grids and fleets of its hyperparameters
        "general": dict(n_uavs=6, observation="local"),
    }

    def __post_init__(self) -> None:
        # YAML and CLIs hand lists; store the canonical tuple (a type conversion, not a fix)
        if isinstance(self.hotspot_sizes, list):
            object.__setattr__(self, "hotspot_sizes", tuple(self.hotspot_sizes))
        # fields not given follow the grid (derived again when dataclasses.replace changes it)
        grid_ok = isinstance(self.grid_cells, int) and not isinstance(self.grid_cells, bool) and self.grid_cells >= 1
        if not grid_ok:  # before the fields that follow it, so that the message names the grid
            raise ValueError(f"MUNConfig.grid_cells={self.grid_cells!r}: must be an int >= 1")
        for name, (per_cell, offset) in GRID_FIELDS.items():
            value = getattr(self, name)
            if grid_ok and (value is None or isinstance(value, FromGrid)):
                object.__setattr__(self, name, FromGrid(per_cell * self.grid_cells + offset))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        def bad(name: str, why: str) -> None:
            raise ValueError(f"MUNConfig.{name}={getattr(self, name)!r}: {why}")

        def is_int(v: Any) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)

        def is_num(v: Any) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        for name in ("grid_cells", "n_uavs", "n_rb", "heatmap_n", "broad_r", "heatmap_iters",
                     "episode_steps", "n_scattered", "local_radius", "coarse_cells", "channel_seed"):
            if not is_int(getattr(self, name)):
                bad(name, "must be an int")
        for name in ("cell_m", "altitude_m", "aperture_deg", "carrier_mhz", "eta_db",
                     "tx_psd_dbm_hz", "noise_psd_dbm_hz", "rb_bandwidth_hz", "r_min_bps",
                     "hotspot_std_m", "hotspot_min_sep_m", "hotspot_margin_m", "coh_r_m",
                     "alpha1", "alpha2", "alpha3", "d_p", "shadowing_db", "indoor_loss_db"):
            if not is_num(getattr(self, name)):
                bad(name, "must be a finite number")
        for name in ("grid_cells", "n_uavs", "n_rb", "episode_steps"):
            if getattr(self, name) < 1:
                bad(name, "must be >= 1")
        for name in ("cell_m", "altitude_m", "carrier_mhz", "rb_bandwidth_hz", "r_min_bps"):
            if getattr(self, name) <= 0:
                bad(name, "must be > 0")
        for name in ("n_scattered", "broad_r", "heatmap_iters", "hotspot_std_m",
                     "hotspot_min_sep_m", "hotspot_margin_m", "coh_r_m", "d_p",
                     "alpha1", "alpha2", "alpha3", "shadowing_db", "channel_seed", "indoor_loss_db"):
            if getattr(self, name) < 0:
                bad(name, "must be >= 0")
        if not 0.0 < self.aperture_deg < 180.0:
            bad("aperture_deg", "must lie in the open interval (0, 180) degrees")
        if not isinstance(self.hotspot_sizes, tuple) or not all(is_int(s) for s in self.hotspot_sizes):
            bad("hotspot_sizes", "must be a tuple of ints")
        if any(s < 0 for s in self.hotspot_sizes):
            bad("hotspot_sizes", "sizes must be >= 0")
        if self.n_users < 1:
            bad("n_scattered", f"there must be at least one user (hotspot_sizes={self.hotspot_sizes})")
        if self.hotspot_margin_m > self.side_m / 2:
            bad("hotspot_margin_m", f"must be <= half the area side (grid_cells x cell_m / 2 = {self.side_m / 2} m)")
        if self.heatmap_n < 2:
            bad("heatmap_n", "must be >= 2")
        if (self.heatmap_n - 1) % self.grid_cells != 0:
            bad("heatmap_n", f"heatmap_n - 1 must be a multiple of grid_cells={self.grid_cells} "
                             f"so the heatmap can be downsampled onto the {self.grid_m}x{self.grid_m} "
                             f"intersections (e.g. {10 * self.grid_cells + 1})")
        if not _one_of(self.rb_model, RB_MODELS):
            bad("rb_model", f"must be one of {RB_MODELS}")
        self._validate_channel(bad)
        if not _one_of(self.reward_mode, REWARD_MODES):
            bad("reward_mode", f"must be one of {REWARD_MODES}")
        if not _one_of(self.observation, OBSERVATIONS):
            bad("observation", f"must be one of {OBSERVATIONS}")
        if self.local_radius < 1:
            bad("local_radius", "must be >= 1")
        if self.coarse_cells < 1 or self.coarse_cells % 2 == 0:
            bad("coarse_cells", "must be an odd int >= 1 (blocks centred on intersections)")
        if not _one_of(self.ud_family, UD_FAMILY_NAMES):
            bad("ud_family", f"must be one of {tuple(UD_FAMILY_NAMES)}")

    def _validate_channel(self, bad) -> None:
        if not _one_of(self.channel, CHANNELS):
            bad("channel", f"must be one of {CHANNELS}")
        if self.channel == "al_hourani":
            if not isinstance(self.channel_env, str) or self.channel_env not in AL_HOURANI_ENVS:
                bad("channel_env", f"channel='al_hourani' needs an environment, one of {tuple(AL_HOURANI_ENVS)}")
        elif self.channel_env is not None:
            bad("channel_env", f"only channel='al_hourani' has environments (channel={self.channel!r}): "
                               "leave it None")
        if not _one_of(self.channel_form, CHANNEL_FORMS):
            bad("channel_form", f"must be one of {CHANNEL_FORMS}")
        if self.radio_map_users not in RADIO_MAP_USERS:
            bad("radio_map_users", f"must be one of {RADIO_MAP_USERS}")
        if self.channel == "radio_map":
            if not isinstance(self.radio_map, str) or not self.radio_map:
                bad("radio_map", "channel='radio_map' needs a table: a committed scene name or the path of an .npz")
            if self.channel_form != "expected":
                bad("channel_form", "channel='radio_map' is a deterministic table: only 'expected'")
            if self.shadowing_db != 0:
                bad("shadowing_db", "channel='radio_map' is a ray-traced table: leave it 0")
            check_radio_table(self)
        elif self.radio_map is not None:
            bad("radio_map", f"only channel='radio_map' reads a table (channel={self.channel!r}): leave it None")
        if self.channel == "paper" and self.channel_form != "expected":
            bad("channel_form", "channel='paper' is always line of sight: only 'expected'")
        if self.channel_seed >= 2**63:
            bad("channel_seed", "must be < 2**63")
        if self.channel in TR36777_ALTITUDES_M:
            low, high = TR36777_ALTITUDES_M[self.channel]
            if not low < self.altitude_m <= high:
                bad("altitude_m", f"channel={self.channel!r} (TR 36.777 Annex B's aerial rows) covers UAV "
                                  f"altitudes in ({low:g}, {high:g}] m: the report gives no model above "
                                  f"{high:g} m, and below {low:g} m refers to TR 38.901's terrestrial "
                                  "models (not implemented here)")
            limit = TR36777_MAX_D2D_M[self.channel]
            if self.coverage_radius_m > limit:
                bad("aperture_deg", f"the coverage radius {self.coverage_radius_m:.0f} m exceeds the "
                                    f"{limit:g} m horizontal range of channel={self.channel!r}")
            if self.channel_form == "sampled" and self.shadowing_db != 0:
                bad("shadowing_db", f"channel={self.channel!r} in the 'sampled' form draws TR 36.777's own "
                                    "shadow fading: leave it 0")

    # ------------------------------------------------------------------ derived
    @property
    def coverage_radius_m(self) -> float:
        """Horizontal radius of a UAV's coverage footprint ``r = H tan(theta / 2)`` (m)."""
        return self.altitude_m * math.tan(math.radians(self.aperture_deg) / 2.0)

    @property
    def side_m(self) -> float:
        """Side of the square area (m)."""
        return self.grid_cells * self.cell_m

    @property
    def grid_m(self) -> int:
        """Intersections per side ``M = grid_cells + 1`` (the state grid)."""
        return self.grid_cells + 1

    @property
    def derived_fields(self) -> Tuple[str, ...]:
        """The fields that follow the grid (not given): a subset of ``heatmap_n``, ``episode_steps``."""
        return tuple(name for name in GRID_FIELDS if isinstance(getattr(self, name), FromGrid))

    @property
    def area_km2(self) -> float:
        """Area of the square (km^2)."""
        return (self.side_m / 1000.0) ** 2

    @property
    def n_users(self) -> int:
        """Total users ``U`` (hot spots plus scattered)."""
        return int(sum(self.hotspot_sizes)) + self.n_scattered

    # ------------------------------------------------------------------ presets / YAML
    @classmethod
    def preset(cls, name: str, **overrides: Any) -> "MUNConfig":
        """The configuration of one of the paper's settings.

        :param name: ``"setting1"``, ``"setting2"`` or ``"setting3"``
        :param overrides: fields to change on top of the preset
        """
        if name not in cls.PRESETS:
            raise ValueError(f"preset={name!r}: unknown preset, expected one of {sorted(cls.PRESETS)}")
        return cls(**{**cls.PRESETS[name], **overrides})

    def to_dict(self, resolved: bool = False) -> Dict[str, Any]:
        """Plain-Python dict of every field (tuples as lists, for YAML).

        :param resolved: write the fields that follow the grid as their values; by default
            they are ``None`` (so a loaded copy follows its grid too)
        """
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["hotspot_sizes"] = list(self.hotspot_sizes)
        for name in GRID_FIELDS:
            out[name] = None if name in self.derived_fields and not resolved else int(out[name])
        return out

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "MUNConfig":
        """Build from a dict; unknown keys raise ``ValueError``.

        :param data: field name -> value
        """
        if not isinstance(data, dict):
            raise ValueError(f"MUNConfig data must be a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"MUNConfig: unknown key(s) {unknown}; known keys are {sorted(known)}")
        return cls(**data)

    def to_yaml(self, path: PathLike | None = None) -> str:
        """Serialise to YAML; also write it (atomically) to ``path`` if given.

        :param path: optional file to write
        :return: the YAML text
        """
        text = yaml.safe_dump(self.to_dict(), sort_keys=False)
        if path is not None:
            atomic_write_text(Path(path), text)
        return text

    @classmethod
    def from_yaml(cls, source: PathLike | str) -> "MUNConfig":
        """Load from a YAML file path or a YAML string.

        :param source: a path to an existing file, or YAML text
        """
        text = str(source)
        looks_like_path = "\n" not in text and text.endswith((".yaml", ".yml"))
        if isinstance(source, os.PathLike) or looks_like_path or ("\n" not in text and Path(text).is_file()):
            if not Path(source).is_file():
                raise FileNotFoundError(f"MUNConfig YAML file {source} does not exist")
            text = Path(source).read_text()
        data = yaml.safe_load(text)
        return cls.from_dict(data)


def fleet_sizes(uavs_per_km2: Sequence[int], grid_cells: int, cell_m: float) -> Tuple[int, ...]:
    """UAV counts on a square of ``grid_cells`` cells of ``cell_m``: each density times the
    area (km^2), rounded, at least 1.

    :param uavs_per_km2: UAVs per km^2
    :param grid_cells: cells per side
    :param cell_m: side of one cell (m)
    """
    area_km2 = (grid_cells * cell_m / 1000.0) ** 2
    return tuple(max(1, int(round(k * area_km2))) for k in uavs_per_km2)


def build_config(settings: Sequence[str], reward_mode: str = "heatmap",
                 rb_model: str = "full_load") -> MUNConfig:
    """The MUNConfig of a (possibly mixed) run: physics of the first setting.

    :param settings: preset names; all must have the same UAV count and user count
    :param reward_mode: ``heatmap`` or ``non_hm``
    :param rb_model: ``full_load`` or ``random``
    """
    if not settings:
        raise ValueError("settings is empty: name at least one of setting1, setting2, setting3")
    cfgs = [MUNConfig.preset(s, reward_mode=reward_mode, rb_model=rb_model) for s in settings]
    n_uavs = {c.n_uavs for c in cfgs}
    if len(n_uavs) != 1:
        raise ValueError(f"settings={list(settings)} mix UAV counts {sorted(n_uavs)}; a scenario has one "
                         "UAV count (group_settings splits a run over several counts into scenarios)")
    return cfgs[0]

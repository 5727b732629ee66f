"""The cells of an evaluation: a column (``teS1``, ``ring/4``, ...) is a scenario and its UDs.

A Table II cell is one (setting, pool): the first ``n_uds`` UDs of the preset's pool
(:func:`sb3_mun.uds.pools.make_pool`, the pools the models were trained on), or of a
generalisation family ``--ud FAMILY``, flown by the preset's (or ``--n-uavs``) UAVs. A cell's
physics (the radio and the channel, :data:`PHYSICS_FIELDS`) can be overridden
(``physics=``, ``evaluate.py --mun``); the baselines and the models' rollouts of the cell then
run under it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from sb3_mun.config import MUNConfig
from sb3_mun.uds import PAPER_POOL_SIZE, family, make_pool

SETTINGS = ("setting1", "setting2", "setting3")
#: the pools of the paper's Table II (the default columns)
POOLS = ("train", "test")
#: every pool a cell can draw from: the table's, and the validation pool that training uses to
#: pick ``best_model.zip`` (column ``vaS1`` ...), disjoint from both
ALL_POOLS = ("train", "val", "test")
#: column prefix of each pool
_POOL_PREFIX = {"train": "tr", "val": "va", "test": "te"}
#: MUNConfig fields of a model's observation (taken from its training config)
_OBSERVATION_FIELDS = ("reward_mode", "heatmap_n", "coh_r_m", "broad_r", "heatmap_iters", "observation",
                       "local_radius", "coarse_cells")
#: MUNConfig fields of a setting's UDs and UAVs (taken from the evaluated preset)
_SCENARIO_FIELDS = ("n_uavs", "hotspot_sizes", "n_scattered", "hotspot_std_m",
                    "hotspot_min_sep_m", "hotspot_margin_m", "ud_family")
#: MUNConfig fields of a cell's physics that an evaluation may override (``physics=``,
#: ``evaluate.py --mun``): the UAVs' altitude and antenna, the radio and the channel. A model
#: plays a cell under the cell's values (:func:`model_cell_cfg`), and the baseline cache keys
#: them (:class:`sb3_mun.placements.cache.BaselineCache`)
PHYSICS_FIELDS = ("altitude_m", "aperture_deg", "carrier_mhz", "eta_db", "tx_psd_dbm_hz", "noise_psd_dbm_hz",
                  "rb_bandwidth_hz", "n_rb", "r_min_bps", "channel", "channel_env", "channel_form",
                  "shadowing_db", "channel_seed", "radio_map", "indoor_loss_db")
#: the channel's fields (recorded in an evaluation's ``protocol``)
CHANNEL_FIELDS = ("channel", "channel_env", "channel_form", "shadowing_db", "channel_seed", "radio_map")


def check_physics(physics: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    """``physics`` as a dict after checking its keys and values.

    :param physics: :data:`PHYSICS_FIELDS` -> value (``None``: none)
    :return: the fields, a whole number given to a float field as a float
    :raises ValueError: a key outside :data:`PHYSICS_FIELDS`, or a value (or combination)
        :class:`~sb3_mun.config.MUNConfig` refuses (its message names the field)
    """
    physics = dict(physics or {})
    unknown = [k for k in physics if k not in PHYSICS_FIELDS]
    if unknown:
        raise ValueError(f"{', '.join(map(repr, unknown))}: not a physics field of a cell; expected fields of "
                         f"{PHYSICS_FIELDS} (the scenario's grid, fleet and UDs have their own options, a "
                         "model's observation is its own)")
    default = MUNConfig()
    for k, v in physics.items():  # 4 -> 4.0 for a float field: one baseline-cache key per value
        if isinstance(getattr(default, k), float) and isinstance(v, int) and not isinstance(v, bool):
            physics[k] = float(v)
    MUNConfig(**physics)  # the config's own error for a bad value
    return physics


def channel_of(cfg: MUNConfig) -> Dict[str, Any]:
    """The channel's fields of ``cfg`` (:data:`CHANNEL_FIELDS`) -> value (``radio_map`` only when
    one is set)."""
    return {f: getattr(cfg, f) for f in CHANNEL_FIELDS if f != "radio_map" or cfg.radio_map is not None}


def channel_text(channel: Dict[str, Any]) -> str:
    """``"paper"``, ``"al_hourani high_rise (expected), shadowing 4 dB, channel seed 0"``, ...
    from :func:`channel_of`'s fields (the draws' seed named only where something is drawn)."""
    text = str(channel.get("channel", "paper"))
    if channel.get("channel_env"):
        text += f" {channel['channel_env']}"
    if channel.get("radio_map"):
        text += f" {channel['radio_map']}"
    if channel.get("channel_form", "expected") != "expected" or text != "paper":
        text += f" ({channel.get('channel_form', 'expected')})"
    drawn = bool(channel.get("shadowing_db")) or channel.get("channel_form") == "sampled"
    if channel.get("shadowing_db"):
        text += f", shadowing {channel['shadowing_db']:g} dB"
    if drawn:
        text += f", channel seed {channel.get('channel_seed', 0)}"
    return text


def column_name(setting: str, pool: str) -> str:
    """``("setting1", "train") -> "trS1"``, ``("setting2", "val") -> "vaS2"``,
    ``("setting3", "test") -> "teS3"``."""
    if pool not in _POOL_PREFIX:
        raise ValueError(f"pool={pool!r}: expected one of {ALL_POOLS}")
    return f"{_POOL_PREFIX[pool]}S{setting[-1]}"


@dataclass
class Cell:
    """One column of the table: a setting's pool under one scenario.

    :param column: e.g. ``"teS1"``
    :param setting: preset name
    :param pool: ``"train"``, ``"val"`` or ``"test"``
    :param cfg: the scenario (preset + ``ud_family`` / ``n_uavs`` / ``rb_model`` overrides)
    :param uds: the UDs ``(n, U, 2)`` (m), or a list of ``(U_k, 2)`` when user counts vary
    :param ud_family: the UD family's name when it is not ``cfg.ud_family`` (benchmark cells)
    :param held_out: for benchmark cells, whether the family is held out from training
    """

    column: str
    setting: str
    pool: str
    cfg: MUNConfig
    uds: Union[np.ndarray, List[np.ndarray]]
    ud_family: Optional[str] = None
    held_out: Optional[bool] = None


def make_cells(settings: Sequence[str] = SETTINGS, pools: Sequence[str] = POOLS, n_uds: int = PAPER_POOL_SIZE,
               ud_family: Optional[str] = None, n_uavs: Optional[int] = None,
               rb_model: str = "full_load", pool_seed: int = 0,
               physics: Optional[Dict[str, Any]] = None) -> List[Cell]:
    """The table's columns, pools outer (in the given order) and settings inner.

    :param settings: preset names
    :param pools: any of ``"train"``, ``"val"``, ``"test"`` (:data:`ALL_POOLS`)
    :param n_uds: UDs per cell (the first ``n_uds`` of the 75-UD pool; the pools are prefix-stable)
    :param ud_family: a generalisation family (``None``: the presets' hot spots)
    :param n_uavs: UAV count replacing the presets' (``None``: keep it)
    :param rb_model: ``"full_load"`` or ``"random"``
    :param pool_seed: seed of ``make_pool``
    :param physics: :data:`PHYSICS_FIELDS` overriding the presets' (:func:`check_physics`)
    """
    physics = check_physics(physics)
    for s in settings:
        if s not in SETTINGS:
            raise ValueError(f"setting={s!r}: expected one of {SETTINGS}")
    for p in pools:
        if p not in ALL_POOLS:
            raise ValueError(f"pool={p!r}: expected one of {ALL_POOLS}")
    if not settings or not pools:
        raise ValueError("settings and pools must each name at least one entry")
    if not (isinstance(n_uds, (int, np.integer)) and n_uds >= 1):
        raise ValueError(f"n_uds={n_uds!r}: must be an int >= 1")
    if ud_family is not None:
        family(ud_family)  # a clear error for an unknown name
    cells = []
    for pool in pools:
        for s in settings:
            overrides: Dict[str, Any] = {"rb_model": rb_model, **physics}
            if ud_family is not None:
                overrides["ud_family"] = ud_family
            if n_uavs is not None:
                overrides["n_uavs"] = n_uavs
            cfg = MUNConfig.preset(s, **overrides)
            _check_uav_count(cfg, s)
            uds = make_pool(cfg, int(n_uds), pool_seed, pool)
            cells.append(Cell(column_name(s, pool), s, pool, cfg, uds))
    return cells


def _check_uav_count(cfg: MUNConfig, setting: str) -> None:
    """Every row places ``cfg.n_uavs`` UAVs on distinct intersections (the models' start
    positions) and K-means makes one cluster of users per UAV."""
    if cfg.n_uavs > cfg.grid_m ** 2:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.grid_m ** 2} intersections of "
                         f"the {cfg.grid_m}x{cfg.grid_m} grid")
    if cfg.n_uavs > cfg.n_users:
        raise ValueError(f"n_uavs={cfg.n_uavs}: more UAVs than the {cfg.n_users} users of {setting} "
                         "(K-means needs a user per UAV)")


def model_cell_cfg(model_cfg: MUNConfig, cell_cfg: MUNConfig) -> MUNConfig:
    """The config a model plays a cell with: the cell's scenario and physics, the model's
    observation (``reward_mode``, heatmap parameters, ``observation`` and its window). A
    ``heatmap_n`` that follows the model's grid follows the cell's.

    :param model_cfg: the model's training config
    :param cell_cfg: the cell's scenario
    """
    if model_cfg.grid_m != cell_cfg.grid_m and model_cfg.observation != "local":
        raise ValueError(f"the model was trained on a {model_cfg.grid_m}x{model_cfg.grid_m} grid, the "
                         f"cell is {cell_cfg.grid_m}x{cell_cfg.grid_m}: the grid shape must match (a model "
                         "over the window of its UAV, observation='local', flies any grid)")
    return dataclasses.replace(cell_cfg, **{f: getattr(model_cfg, f) for f in _OBSERVATION_FIELDS})

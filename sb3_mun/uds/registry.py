"""The UD families: every family defined once, under one name, with one signature.

A family is a :class:`UDFamily`: its generator (:mod:`sb3_mun.uds.shapes`,
``generate(cfg, n_users, rng)``) and what it is used for, as data: whether the broad training
stream draws it (``stream``), whether the UD benchmark scores it (``benchmark``) and whether
it is held out (``held_out``: a benchmark family that no stream UD is ever of). The same name
is used by ``evaluate.py --ud``, ``MUNConfig(ud_family=...)``, the stream and the benchmark.

A new family is one :func:`register` call (or a line in :data:`FAMILIES`); its ``pool_key``
(default: its name) is mixed into the seeds of its pools, so that a pool's UDs stay the same
whatever the family is called.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from sb3_mun.config import UD_FAMILY_NAMES, MUNConfig
from sb3_mun.uds import shapes

#: the splits of every pool and of the stream: training, test, and the validation UDs that
#: pick ``best_model.zip`` (so that the test UDs stay unseen); no two splits share a UD
SPLITS = {"train": 0, "test": 1, "val": 2}

#: ``generate(cfg, n_users, rng) -> (n_users, 2)`` positions (m)
Generator = Callable[[MUNConfig, int, np.random.Generator], np.ndarray]


@dataclass(frozen=True)
class UDFamily:
    """One UD family.

    :param name: its name (``--ud``, ``MUNConfig.ud_family``, benchmark columns ``<name>/<I>``)
    :param generate: ``generate(cfg, n_users, rng) -> (n_users, 2)`` positions (m)
    :param stream: the broad training stream draws it
    :param benchmark: the UD benchmark scores it
    :param held_out: a benchmark family never drawn by the stream (and of no stream kind's shape)
    :param pool_key: the text mixed into its pools' seeds (default: ``name``)
    """

    name: str
    generate: Generator
    stream: bool = False
    benchmark: bool = False
    held_out: bool = False
    pool_key: Optional[str] = None

    def __post_init__(self) -> None:
        if self.held_out and (self.stream or not self.benchmark):
            raise ValueError(f"UDFamily {self.name!r}: a held-out family is a benchmark family the stream never draws")

    @property
    def key(self) -> str:
        """The text mixed into its pools' seeds."""
        return self.pool_key or self.name


#: every family, in the order of the tables
FAMILIES: Dict[str, UDFamily] = {}


def register(family: UDFamily) -> UDFamily:
    """Add a family (its name must be new); ``MUNConfig(ud_family=...)`` then accepts its name
    (:data:`sb3_mun.config.UD_FAMILY_NAMES`).

    :param family: the family
    """
    if family.name in FAMILIES:
        raise ValueError(f"UD family {family.name!r} is already registered")
    FAMILIES[family.name] = family
    UD_FAMILY_NAMES.append(family.name)
    return family


for _family in (
    # the paper's hot spots, and the families of Table II-style generalisation cells
    UDFamily("paper_hotspots", shapes.paper_hotspots, pool_key="hotspots"),
    UDFamily("centred_ring", shapes.centred_ring, pool_key="ring"),
    UDFamily("line", shapes.line),
    UDFamily("many_hotspots", shapes.many_hotspots),
    # the UD benchmark's families drawn like the stream: its kinds (stream=True) and special
    # cases of its hot spots, in the order of the benchmark's tables
    UDFamily("hotspots", shapes.hotspots, stream=True, benchmark=True),
    UDFamily("corner_clusters", shapes.corner_clusters, benchmark=True),
    UDFamily("oversize_hotspot", shapes.oversize_hotspot, benchmark=True),
    UDFamily("ring", shapes.ring, stream=True, benchmark=True),
    UDFamily("road", shapes.road, stream=True, benchmark=True),
    UDFamily("uniform", shapes.uniform, stream=True, benchmark=True),
    UDFamily("cluster_grid", shapes.cluster_grid, stream=True, benchmark=True),
    # held out: shapes the stream's kinds cannot make
    UDFamily("spiral", shapes.spiral, benchmark=True, held_out=True),
    UDFamily("street_grid", shapes.street_grid, benchmark=True, held_out=True),
    UDFamily("campus_blocks", shapes.campus_blocks, benchmark=True, held_out=True),
):
    register(_family)


def family(name: str, field: str = "ud_family") -> UDFamily:
    """The family called ``name``.

    :param name: a name of :data:`FAMILIES`
    :param field: the option or field named in the error
    :raises ValueError: an unknown name (the error lists the known ones)
    """
    try:
        return FAMILIES[name]
    except (KeyError, TypeError):
        raise ValueError(f"{field}={name!r}: expected one of {tuple(FAMILIES)}") from None


def family_names(stream: Optional[bool] = None, benchmark: Optional[bool] = None,
                 held_out: Optional[bool] = None) -> Tuple[str, ...]:
    """Names of the families with the given flags (``None``: either), in registry order.

    :param stream: drawn by the stream
    :param benchmark: scored by the benchmark
    :param held_out: held out from the stream
    """
    return tuple(f.name for f in FAMILIES.values()
                 if (stream is None or f.stream == stream) and (benchmark is None or f.benchmark == benchmark)
                 and (held_out is None or f.held_out == held_out))


#: kinds the training stream draws (each UD: one kind, chosen uniformly)
STREAM_KINDS = family_names(stream=True)
#: benchmark families that no stream UD is ever of
HELD_OUT_FAMILIES = family_names(held_out=True)
#: benchmark families drawn like the stream (a kind of it, or a special case of its hot spots)
IN_STREAM_FAMILIES = family_names(benchmark=True, held_out=False)
#: every family of the UD benchmark, held-out ones last (the order of its tables)
BENCHMARK_FAMILIES = IN_STREAM_FAMILIES + HELD_OUT_FAMILIES

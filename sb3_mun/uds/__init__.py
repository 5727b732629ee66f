"""User distributions (UDs), with numpy only: the UD families (:mod:`~sb3_mun.uds.registry`,
their shapes in :mod:`~sb3_mun.uds.shapes`), the paper's seeded pools and the UD benchmark's
(:mod:`~sb3_mun.uds.pools`), and the broad training stream (:mod:`~sb3_mun.uds.stream`)."""

from sb3_mun.uds.pools import (BENCHMARK_N_UAVS, PAPER_POOL_SIZE, benchmark_pool, make_pool, paper_pool, sample_ud,
                               validate_users)
from sb3_mun.uds.registry import (BENCHMARK_FAMILIES, FAMILIES, HELD_OUT_FAMILIES, SPLITS, STREAM_KINDS, UDFamily,
                                  family, family_names, register)
from sb3_mun.uds.stream import STREAM_USERS, sample_stream_ud, stream_rng, stream_users_range

__all__ = ["BENCHMARK_FAMILIES", "BENCHMARK_N_UAVS", "FAMILIES", "HELD_OUT_FAMILIES", "PAPER_POOL_SIZE", "SPLITS",
           "STREAM_KINDS", "STREAM_USERS", "UDFamily", "benchmark_pool", "family", "family_names", "make_pool",
           "paper_pool", "register", "sample_stream_ud", "sample_ud", "stream_rng", "stream_users_range",
           "validate_users"]

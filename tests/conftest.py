"""Shared fixtures and the hypothesis profile of the test suite."""

from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")  # before anything imports matplotlib

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from sb3_mun.config import MUNConfig

# numba compiles on first call (cached afterwards): no per-example deadline; a modest number
# of examples keeps the whole suite fast on two cores
settings.register_profile(
    "sb3_mun",
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("thorough", deadline=None, max_examples=1000,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "sb3_mun"))


@pytest.fixture
def cfg() -> MUNConfig:
    """The paper's Table I (setting 1)."""
    return MUNConfig()


@pytest.fixture(params=["setting1", "setting2", "setting3"])
def preset_cfg(request) -> MUNConfig:
    """Each of the paper's three settings."""
    return MUNConfig.preset(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


# small batches: one torch thread is fastest and keeps the suite steady on a busy 2-core machine
import torch  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture
def train_in_process(capsys):
    """``train.py --threads 1 --no-progress-bar *args`` in this process, as a callable of the
    arguments: its exit code, standard output and standard error (the torch threads it sets
    are restored)."""
    from sb3_mun.cli.train import main

    def run(*args):
        threads = torch.get_num_threads()
        capsys.readouterr()
        try:
            code = main(["--threads", "1", "--no-progress-bar", *args], prog="train.py")
        except SystemExit as exc:
            code = exc.code
        finally:
            torch.set_num_threads(threads)
        out, err = capsys.readouterr()
        return code, out, err

    return run

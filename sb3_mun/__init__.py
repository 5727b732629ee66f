"""sb3_mun: a Stable-Baselines3 plugin for multi-UAV network user-connectivity maximisation."""

from sb3_mun.config import MUNConfig
from sb3_mun import uds  # noqa: F401  the UD families' registry: the names MUNConfig.ud_family accepts

#: the one version of the package: pyproject.toml reads it (setuptools dynamic metadata), and
#: the top release of CHANGELOG.md names it
__version__ = "0.4.0"
__all__ = ["MUNConfig", "__version__"]

"""sb3_mun: a Stable-Baselines3 plugin for multi-UAV network user-connectivity maximisation."""

from sb3_mun.config import MUNConfig

__version__ = "0.1.0"
__all__ = ["MUNConfig", "__version__"]

"""SB3's DQN for the MUN: :class:`~sb3_mun.dqn.dqn.MUNDQN` and its replay buffers."""

from sb3_mun.dqn.dqn import MUNDQN

__all__ = ["MUNDQN"]

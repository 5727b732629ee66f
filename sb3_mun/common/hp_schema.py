"""The schema of the hyperparameters: every key that ``dqn.yml`` and ``teacher.yml`` accept, its
type and its range, checked once when a run's hyperparameters are read
(:func:`sb3_mun.common.hyperparams.load_hyperparams`), before any compute.

The schema is a table of :class:`Key` entries (a flat mapping of scalars and short lists):
one ``ValueError`` names the key, the value, where it came from and what is expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, Optional, Sequence, Tuple


@dataclass(frozen=True)
class Key:
    """One hyperparameter.

    :param kind: ``int``, ``float``, ``bool``, ``str``, ``ints`` (a non-empty list of whole
        numbers), ``strs`` (a list, possibly empty, of distinct non-empty texts), ``dict`` or ``lr`` (a number or rl-baselines3-zoo's ``lin_<number>``)
    :param low: the smallest value (of each element of ``ints``)
    :param high: the largest value
    :param low_open: ``low`` itself excluded
    :param choices: the values a ``str`` may take
    """

    kind: str
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    choices: Tuple[str, ...] = ()

    def expected(self) -> str:
        """What the key takes, in words."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        what = {"int": "a whole number", "float": "a number", "bool": "true or false", "str": "a text",
                "ints": "a list of whole numbers",
                "strs": "a list of distinct names", "dict": "a mapping", "lr": "a number or lin_<number>"}[self.kind]
        if self.low is not None and self.high is not None:
            return f"{what} in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"
        if self.low is not None:
            return f"{what} {'>' if self.low_open else '>='} {self.low:g}"
        return what

    def valid(self, value: Any) -> bool:
        """Whether ``value`` is of this key's type and range."""
        if self.kind == "bool":
            return isinstance(value, bool)
        if self.kind == "str":
            return isinstance(value, str) and bool(value) and (not self.choices or value in self.choices)
        if self.kind == "dict":
            return isinstance(value, dict)
        if self.kind == "strs":
            return (isinstance(value, (list, tuple)) and all(isinstance(v, str) and v for v in value)
                    and len(set(value)) == len(value))
        if self.kind == "ints":
            return (isinstance(value, (list, tuple)) and len(value) > 0
                    and all(_is_int(v) and self._in_range(v) for v in value))
        if self.kind == "lr":
            if isinstance(value, str) and value.startswith("lin_"):
                try:
                    value = float(value[len("lin_"):])
                except ValueError:
                    return False
            return _is_number(value) and value > 0
        if self.kind == "int":
            return _is_int(value) and self._in_range(value)
        return _is_number(value) and self._in_range(value)

    def _in_range(self, value: float) -> bool:
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return self.high is None or value <= self.high


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


COUNT = Key("int", 1)
FRACTION = Key("float", 0.0, 1.0)
POSITIVE = Key("float", 0.0, low_open=True)

#: keys of both methods
COMMON = {
    "arch": Key("str", choices=("cpu", "paper", "general", "local")),  # sb3_mun.policies.ARCH_PRESETS
    "n_uavs": Key("ints", 1, 64),
    "eval_every_s": Key("float", 0.0),  # 0: after every round (teacher) or step
    "n_val_uds": COUNT,
    "symmetry_augment": Key("bool"),
    "batch_size": COUNT,
    "learning_rate": Key("lr"),
    "gradient_steps": COUNT,
}
#: ``dqn.yml`` (SB3 DQN's arguments and the run's own keys)
DQN_KEYS: Dict[str, Key] = {
    **COMMON,
    "n_timesteps": COUNT,
    "policy": Key("str", choices=("CnnPolicy",)),
    "n_envs": COUNT,
    "gamma": FRACTION,
    "buffer_size": COUNT,
    "learning_starts": Key("int", 0),
    "train_freq": COUNT,
    "tau": Key("float", 0.0, 1.0, low_open=True),
    "target_update_interval": COUNT,
    "exploration_initial_eps": FRACTION,
    "exploration_final_eps": FRACTION,
    "exploration_fraction": FRACTION,
    "max_grad_norm": POSITIVE,
    "n_steps": COUNT,
    "reward_scale": POSITIVE,
    "episodes_per_ud": COUNT,
    "train_uds_per_setting": COUNT,
    "replay_obs_dtype": Key("str", choices=("float16", "float32")),
    "policy_kwargs": Key("dict"),
}
#: ``teacher.yml`` (:class:`~sb3_mun.imitation.config.ImitationConfig`'s fields and ``arch``)
TEACHER_KEYS: Dict[str, Key] = {
    **COMMON,
    "grid_cells": Key("ints", 1, 200),
    "max_minutes": POSITIVE,
    "first_round_uds": COUNT,
    "uds_per_round": COUNT,
    "final_lr_fraction": FRACTION,
    "weight_decay": Key("float", 0.0),
    "epsilon_rollin": FRACTION,
    "epsilon_rollout": FRACTION,
    "max_samples": COUNT,
    "n_jobs": COUNT,
    "teacher_restarts": COUNT,
    "radio_maps": Key("strs"),
}
#: the schema of each method
SCHEMAS = {"dqn": DQN_KEYS, "teacher": TEACHER_KEYS}


def check_hyperparams(hp: Dict[str, Any], method: str, sources: Sequence[str] = ()) -> None:
    """Check every hyperparameter of a run against :data:`SCHEMAS`, and the pairs that bound
    each other (``buffer_size >= batch_size``, ``exploration_final_eps <= exploration_initial_eps``).

    :param hp: the hyperparameters
    :param method: ``"dqn"`` or ``"teacher"``
    :param sources: where the values came from, for the message (the file, ``--params``)
    :raises ValueError: one line naming the key, the value, the source and what is expected
    """
    schema = SCHEMAS[method]
    where = f" (from {' and '.join(sources)})" if sources else ""
    unknown = sorted(set(hp) - set(schema))
    if unknown:
        raise ValueError(f"hyperparameter(s) {unknown}{where}: not keys of the {method} method; known keys "
                         f"are {sorted(schema)}")
    for key, value in hp.items():
        if not schema[key].valid(value):
            raise ValueError(f"hyperparameter {key}={value!r}{where}: expected {schema[key].expected()}")
    if method == "dqn":
        if "buffer_size" in hp and "batch_size" in hp and hp["buffer_size"] < hp["batch_size"]:
            raise ValueError(f"hyperparameter buffer_size={hp['buffer_size']!r}{where}: must be >= "
                             f"batch_size={hp['batch_size']!r}")
        initial, final = hp.get("exploration_initial_eps", 1.0), hp.get("exploration_final_eps", 0.05)
        if final > initial:
            raise ValueError(f"hyperparameter exploration_final_eps={final!r}{where}: must be <= "
                             f"exploration_initial_eps={initial!r}")

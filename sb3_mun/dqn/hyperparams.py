"""The DQN method's hyperparameters: from the YAML of :mod:`sb3_mun.common.hyperparams` to
:class:`~sb3_mun.dqn.dqn.MUNDQN`'s constructor arguments."""

from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Union

from stable_baselines3.common.utils import LinearSchedule

from sb3_mun.dqn.buffers import OBS_DTYPES, CompactNStepReplayBuffer, SymmetricNStepReplayBuffer

#: keys of the YAML that are not DQN constructor arguments
NON_DQN_KEYS = ("n_timesteps", "arch", "n_envs", "reward_scale", "episodes_per_ud", "policy",
                "train_uds_per_setting", "symmetry_augment", "replay_obs_dtype",
                # runs on the broad stream: UAV counts and the wall-clock validations
                "n_uavs", "eval_every_s", "n_val_uds")
#: a run of at most this many times ``learning_starts`` is a smoke run (see :func:`smoke_learning_starts`)
SMOKE_FACTOR = 2


def learning_rate_schedule(value: Any) -> Union[float, Callable[[float], float]]:
    """A learning rate of the YAML: a number, or rl-baselines3-zoo's ``"lin_<initial>"`` (linear
    decay from ``initial`` to 0 over the run, SB3's ``progress_remaining`` going 1 -> 0).

    :param value: ``3.5e-4`` or ``"lin_3.5e-4"``
    """
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            initial = float(value[len("lin_"):])
        except ValueError:
            initial = float("nan")
        if not initial > 0:
            raise ValueError(f"learning_rate={value!r}: expected lin_<positive number>, e.g. lin_3.5e-4")
        return LinearSchedule(initial, 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ValueError(f"learning_rate={value!r}: expected a positive number or lin_<number>")
    return float(value)


def dqn_arguments(hp: Dict[str, Any]) -> Dict[str, Any]:
    """The DQN constructor arguments of a run's hyperparameters (``policy_kwargs`` aside).

    Turns ``learning_rate`` into a number or schedule (:func:`learning_rate_schedule`),
    ``symmetry_augment: true`` into :class:`~sb3_mun.dqn.buffers.SymmetricNStepReplayBuffer`
    and ``replay_obs_dtype: float16`` (without augmentation) into
    :class:`~sb3_mun.dqn.buffers.CompactNStepReplayBuffer`, each with the run's ``n_steps``,
    ``gamma`` and ``replay_obs_dtype`` (absent: ``float32``, SB3's storage).

    :param hp: hyperparameters (:func:`load_hyperparams`)
    """
    kwargs = {k: v for k, v in hp.items() if k not in NON_DQN_KEYS and k != "policy_kwargs"}
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = learning_rate_schedule(kwargs["learning_rate"])
    augment = hp.get("symmetry_augment", False)
    if not isinstance(augment, bool):
        raise ValueError(f"symmetry_augment={augment!r}: expected true or false")
    obs_dtype = hp.get("replay_obs_dtype", "float32")
    if obs_dtype not in OBS_DTYPES:
        raise ValueError(f"replay_obs_dtype={obs_dtype!r}: expected one of {OBS_DTYPES}")
    if augment or obs_dtype != "float32":
        kwargs["replay_buffer_class"] = SymmetricNStepReplayBuffer if augment else CompactNStepReplayBuffer
        kwargs["replay_buffer_kwargs"] = {"n_steps": int(kwargs.get("n_steps", 1)),
                                          "gamma": float(kwargs.get("gamma", 0.99)),
                                          "obs_dtype": obs_dtype}
    return kwargs


def smoke_learning_starts(total_timesteps: int, learning_starts: int) -> Optional[int]:
    """The ``learning_starts`` of a run too short to learn, or ``None`` for a normal run.

    A run of at most :data:`SMOKE_FACTOR` ``* learning_starts`` timesteps would make a handful
    of gradient steps, or none: it starts learning after ``max(100, total // 10)`` timesteps
    instead, so that a smoke test exercises the updates.

    :param total_timesteps: timesteps of the run
    :param learning_starts: the hyperparameters' ``learning_starts``
    """
    if total_timesteps > SMOKE_FACTOR * learning_starts:
        return None
    return min(int(learning_starts), max(100, total_timesteps // 10))

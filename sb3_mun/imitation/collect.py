"""DAgger's state collection: the current policy flown on fresh UDs, here or on workers.

Each UD's episode draws its random moves from a generator of its own
(:func:`rollout_rng`: the run's seed and the UD's number in the stream), and the policy's
greedy moves do not depend on the batch of UDs an episode is played in
(:mod:`sb3_mun.policies.greedy`); so a UD's states are the same whichever UDs are flown beside
it, in whichever process. :func:`policy_positions` shares the UDs out through
:class:`sb3_mun.common.runner.Engine`: in this process with the live model, or in groups to
local processes or a Ray cluster, the model sent once per call as its ``.zip`` bytes (no
shared filesystem assumed); the positions come back to the caller.
"""

from __future__ import annotations

import dataclasses
import io
import zipfile
from dataclasses import dataclass
from typing import Dict, List, Sequence, Tuple

import numpy as np

from sb3_mun.common.runner import Engine
from sb3_mun.common.scheduling import share_out
from sb3_mun.config import MUNConfig
from sb3_mun.evaluation.loading import ShippedModel
from sb3_mun.evaluation.rollout import rollout_many

#: spawn key of the rollouts' generators (beside the run's own, ``0xDA6``)
ROLLOUT_KEY = (0xDA6, 1)


def rollout_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of the random moves of stream UD ``index``'s episode in a run of ``seed``.

    :param seed: the run's seed
    :param index: the UD's number in the run's training stream
    """
    return np.random.default_rng(np.random.SeedSequence(entropy=int(seed), spawn_key=(*ROLLOUT_KEY, int(index))))


class EpsilonGreedy:
    """A model's greedy moves, each replaced with probability ``epsilon`` by a random move
    drawn from its episode's own generator (``predict`` as SB3's, for
    :func:`sb3_mun.evaluation.rollout.rollout_many` with ``stop_on_cycle=False``: every step's
    batch holds each episode's ``n_uavs`` observations, in the episodes' order).

    :param model: an SB3 model
    :param epsilon: probability of a random move
    :param rngs: one generator per episode
    :param n_uavs: UAVs per episode
    """

    def __init__(self, model, epsilon: float, rngs: Sequence[np.random.Generator], n_uavs: int) -> None:
        self.model = model
        self.epsilon = epsilon
        self.rngs = list(rngs)
        self.n_uavs = int(n_uavs)
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(self, observation: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        actions, _ = self.model.predict(observation, deterministic=True)
        actions = np.array(actions, copy=True)
        if len(actions) != len(self.rngs) * self.n_uavs:
            raise ValueError(f"a batch of {len(actions)} observations for {len(self.rngs)} episodes of "
                             f"{self.n_uavs} UAVs: every episode must be stepped at every step")
        for k, rng in enumerate(self.rngs):
            block = actions[k * self.n_uavs:(k + 1) * self.n_uavs]
            noise = rng.random(self.n_uavs) < self.epsilon
            block[noise] = rng.integers(self.action_space.n, size=int(noise.sum()))
        return actions, None


@dataclass(frozen=True)
class Flights:
    """Episodes to fly on one grid: per UD its users, UAV count, start and stream number.

    :param cfg: the scenario of the grid (``n_uavs`` is set per UD)
    :param uds: UDs ``(U_k, 2)`` (m)
    :param counts: UAV count of each UD
    :param starts: ``(I_k, 2)`` start positions of each UD
    :param indices: each UD's number in the run's stream (its generator: :func:`rollout_rng`)
    :param seed: the run's seed
    :param epsilon: probability of a random move per UAV and step
    """

    cfg: MUNConfig
    uds: Tuple[np.ndarray, ...]
    counts: Tuple[int, ...]
    starts: Tuple[np.ndarray, ...]
    indices: Tuple[int, ...]
    seed: int
    epsilon: float

    def subset(self, idx: Sequence[int]) -> "Flights":
        """The flights of the UDs ``idx``."""
        return dataclasses.replace(self, uds=tuple(self.uds[j] for j in idx), counts=tuple(self.counts[j] for j in idx),
                                   starts=tuple(self.starts[j] for j in idx),
                                   indices=tuple(self.indices[j] for j in idx))


def fly(model, flights: Flights) -> List[np.ndarray]:
    """The positions of each UD's epsilon-greedy episode (the network alone, every step).

    :param model: an SB3 model (eval mode)
    :param flights: the episodes
    :return: per UD ``(T + 1, I_k, 2)`` grid indices
    """
    out: List[np.ndarray] = [np.empty(0)] * len(flights.uds)
    for k in sorted(set(flights.counts)):
        idx = [j for j, c in enumerate(flights.counts) if c == k]
        explorer = EpsilonGreedy(model, flights.epsilon, [rollout_rng(flights.seed, flights.indices[j]) for j in idx], k)
        episodes = rollout_many(explorer, dataclasses.replace(flights.cfg, n_uavs=k), [flights.uds[j] for j in idx],
                                start_positions=[flights.starts[j] for j in idx], stop_on_cycle=False, refine=False)
        for j, e in zip(idx, episodes):
            out[j] = e.positions
    return out


def _load_policy(shipped: ShippedModel):
    """A worker's context: the model of the bytes, on the CPU with one torch thread."""
    import torch

    torch.set_num_threads(1)
    model = shipped.load("cpu")
    model.policy.set_training_mode(False)
    return model


def _fly_task(model, flights: Flights) -> List[np.ndarray]:
    return fly(model, flights)


def model_bytes(model) -> bytes:
    """A DQN's ``.zip`` in memory, as the shipped models are: the target network's weights as
    zeros (it does not act; :func:`sb3_mun.evaluation.loading.load_dqn` copies the Q-network
    into a zero target) and the members deflated, so about the Q-network's size. ``model``
    itself is left as it is.

    :param model: an SB3 DQN
    """
    import torch

    buf = io.BytesIO()
    model.save(buf)
    out = io.BytesIO()
    with zipfile.ZipFile(buf) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "policy.pth":
                state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
                state = {k: torch.zeros_like(v) if k.startswith("q_net_target.") else v for k, v in state.items()}
                slim = io.BytesIO()
                torch.save(state, slim)
                data = slim.getvalue()
            zout.writestr(item.filename, data)
    return out.getvalue()


def policy_positions(model, flights: Sequence[Flights], engine: Engine) -> List[List[np.ndarray]]:
    """:func:`fly` of each grid's flights on ``engine``: here with ``model`` itself when the
    engine is local, else in groups of UDs (about two per worker and grid, balanced by UAV
    count) with the model sent as bytes, once per worker.

    :param model: the current SB3 model
    :param flights: the flights, one per grid
    :param engine: where they fly
    :return: per flights, per UD, the ``(T + 1, I_k, 2)`` positions
    """
    model.policy.set_training_mode(False)
    if engine.kind == "local" or sum(len(f.uds) for f in flights) < 2:
        return [fly(model, f) for f in flights]
    tasks: List[Flights] = []
    where: List[Tuple[int, List[int]]] = []
    for i, f in enumerate(flights):
        for group in share_out([float(c) for c in f.counts], min(len(f.uds), 2 * engine.workers)):
            tasks.append(f.subset(group))
            where.append((i, group))
    parts = engine.map(_fly_task, tasks, shared=ShippedModel("model.zip", model_bytes(model)), setup=_load_policy,
                       costs=[sum(t.counts) * t.cfg.episode_steps for t in tasks])
    out: Dict[int, List[np.ndarray]] = {i: [np.empty(0)] * len(f.uds) for i, f in enumerate(flights)}
    for (i, group), positions in zip(where, parts):
        for j, p in zip(group, positions):
            out[i][j] = p
    return [out[i] for i in range(len(flights))]

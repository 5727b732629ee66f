"""Teacher-guided training of the general policy: DAgger on the shared Q-network.

One SB3 DQN Q-network (:class:`~sb3_mun.policies.ResNetExtractor` body), shared by every UAV,
learns to pick the teacher's moves (:mod:`sb3_mun.placements.teacher`) from each UAV's own 3-channel
state; execution stays distributed and greedy (``argmax`` of the Q-values, as any MA-CDQL
model), and the result is an ordinary model zip that :func:`sb3_mun.evaluation.loading.load_model`
and ``evaluate.py`` take.

The loop, within a wall-time budget:

1. **Roll-in** (round 0): fresh UDs of the broad stream
   (:func:`sb3_mun.uds.stream.sample_stream_ud`), each flown by a random UAV count
   (2-6) from distinct random starts along the teacher's moves, with random moves mixed in
   (``epsilon_rollin``), so that states off the teacher's paths are seen too.
2. **DAgger rounds**: fresh UDs flown by the current policy (greedy, ``epsilon_rollout``
   random moves); every visited state is labelled with the teacher's correct moves and added
   to the aggregated data set (the oldest samples leave it beyond ``max_samples``).
3. After each round, ``gradient_steps`` minibatch updates of a multi-label cross-entropy on
   the Q-values seen as logits, ``-log sum_{a correct} softmax(Q(s))_a``, each minibatch
   under a random one of the square's 8 symmetries (states and moves transformed together).
4. Every ``eval_every_s`` seconds: the greedy policy on a fixed validation set of stream UDs
   (never the benchmark's test pools), scored as served users over the best known; the best
   is saved as ``best_model.zip``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
import torch

from sb3_mun.common.files import atomic_write_text, atomic_write_with
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves, random_start_positions
from sb3_mun.core.observation import observation_map
from sb3_mun.placements.teacher import BEST_KNOWN_RESTARTS, follow_labels, move_labels, teacher_positions_many
from sb3_mun.policies.symmetry import ELEMENTS, symmetry_tables, transform_observations
from sb3_mun.uds import sample_stream_ud, stream_rng

#: the most UAVs a sample of the data set holds (positions are padded to it)
MAX_UAVS = 8


@dataclass
class ImitationConfig:
    """Settings of :func:`train_imitation` (saved in the run's ``config.yaml``).

    :param n_uavs: UAV counts of the training UDs (each UD: one, uniformly)
    :param max_minutes: wall-time budget of the whole run (labelling included)
    :param first_round_uds: UDs of the roll-in round
    :param uds_per_round: fresh UDs of each DAgger round
    :param gradient_steps: minibatch updates after each round
    :param batch_size: samples per minibatch
    :param learning_rate: Adam's initial step size, decayed linearly in wall time to
        ``final_lr_fraction`` of it at the end of the budget
    :param final_lr_fraction: the learning rate at the end, as a fraction of the initial one
    :param weight_decay: Adam's L2 weight decay
    :param epsilon_rollin: probability of a random move in the roll-in
    :param epsilon_rollout: probability of a random move in the DAgger rollouts
    :param max_samples: size of the aggregated data set (oldest samples dropped)
    :param symmetry_augment: each minibatch under a random symmetry of the square
    :param eval_every_s: wall seconds between validations
    :param n_val_uds: stream UDs of the validation set (UAV counts in turn)
    :param n_jobs: processes for the teacher's placements
    :param teacher_restarts: local-search descents of the teacher
    """

    n_uavs: Tuple[int, ...] = (2, 3, 4, 5, 6)
    max_minutes: float = 60.0
    first_round_uds: int = 1500
    uds_per_round: int = 400
    gradient_steps: int = 600
    batch_size: int = 256
    learning_rate: float = 1e-3
    final_lr_fraction: float = 0.05
    weight_decay: float = 1e-5
    epsilon_rollin: float = 0.3
    epsilon_rollout: float = 0.1
    max_samples: int = 1_500_000
    symmetry_augment: bool = True
    eval_every_s: float = 300.0
    n_val_uds: int = 100
    n_jobs: int = 2
    teacher_restarts: int = 5

    def __post_init__(self) -> None:
        self.n_uavs = tuple(int(k) for k in self.n_uavs)
        if not self.n_uavs or min(self.n_uavs) < 1 or max(self.n_uavs) > MAX_UAVS:
            raise ValueError(f"n_uavs={self.n_uavs}: UAV counts must lie in 1..{MAX_UAVS}")
        for name in ("first_round_uds", "uds_per_round", "gradient_steps", "batch_size", "max_samples",
                     "n_val_uds", "n_jobs", "teacher_restarts"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"ImitationConfig.{name}={v!r}: must be an int >= 1")
        if not self.max_minutes > 0:
            raise ValueError(f"ImitationConfig.max_minutes={self.max_minutes!r}: must be > 0")
        for name in ("epsilon_rollin", "epsilon_rollout", "final_lr_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ImitationConfig.{name}={getattr(self, name)!r}: must lie in [0, 1]")
        if not self.learning_rate > 0:
            raise ValueError(f"ImitationConfig.learning_rate={self.learning_rate!r}: must be > 0")


# ----------------------------------------------------------------------------- data set
class LabelledStates:
    """The aggregated data set: per sample a UD, the UAV positions, which UAV, correct moves.

    Observations are rebuilt per minibatch from the UD's map (:meth:`observations`), so a
    sample costs 25 bytes instead of a float32 ``(3, M, M)`` state.

    :param grid_m: intersections per side ``M``
    :param max_samples: samples kept (oldest dropped first)
    """

    def __init__(self, grid_m: int, max_samples: int) -> None:
        self.grid_m = grid_m
        self.max_samples = max_samples
        self.maps: List[np.ndarray] = []
        self._chunks: List[Tuple[np.ndarray, ...]] = []
        self._cat: Optional[Tuple[np.ndarray, ...]] = None
        self._maps_arr: Optional[np.ndarray] = None  # self.maps stacked, rebuilt after add_map

    def add_map(self, obs_map: np.ndarray) -> int:
        """Register a UD's state channel 0; returns its index."""
        self.maps.append(np.asarray(obs_map, dtype=np.float32))
        self._maps_arr = None
        return len(self.maps) - 1

    def add_episode(self, ud: int, positions: np.ndarray, labels: np.ndarray) -> None:
        """Add every UAV of every step of one episode.

        :param ud: index of the UD's map
        :param positions: ``(T, I, 2)`` positions of the labelled steps
        :param labels: ``(T, I, 5)`` correct moves
        """
        t_steps, n_uavs, _ = positions.shape
        padded = np.full((t_steps, MAX_UAVS, 2), -1, dtype=np.int8)
        padded[:, :n_uavs] = positions
        pos = np.repeat(padded, n_uavs, axis=0)  # (T * I, MAX, 2)
        agent = np.tile(np.arange(n_uavs, dtype=np.int8), t_steps)
        self._chunks.append((np.full(t_steps * n_uavs, ud, dtype=np.int32), pos,
                             np.full(t_steps * n_uavs, n_uavs, dtype=np.int8), agent,
                             labels.reshape(-1, labels.shape[-1]).astype(bool)))
        self._cat = None

    def __len__(self) -> int:
        return sum(len(c[0]) for c in self._chunks)

    def _arrays(self) -> Tuple[np.ndarray, ...]:
        if self._cat is None:
            cat = tuple(np.concatenate([c[k] for c in self._chunks]) for k in range(5))
            if len(cat[0]) > self.max_samples:
                cat = tuple(a[-self.max_samples:] for a in cat)
            self._chunks = [cat]
            self._cat = cat
        return self._cat

    def sample(self, batch_size: int, rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
        """A random minibatch: ``(observations (B, 3, M, M) float32, labels (B, 5) bool)``."""
        ud, pos, n, agent, labels = self._arrays()
        idx = rng.integers(len(ud), size=batch_size)
        return self.observations(ud[idx], pos[idx], n[idx], agent[idx]), labels[idx]

    def observations(self, ud: np.ndarray, pos: np.ndarray, n: np.ndarray, agent: np.ndarray) -> np.ndarray:
        """The 3-channel states of samples (as :func:`sb3_mun.core.observation.position_channels`)."""
        m = self.grid_m
        b = len(ud)
        if self._maps_arr is None:
            self._maps_arr = np.stack(self.maps)
        obs = np.zeros((b, 3, m, m), dtype=np.float32)
        obs[:, 0] = self._maps_arr[ud]
        rows = np.arange(b)
        own = pos[rows, agent].astype(np.int64)
        obs[rows, 1, own[:, 0], own[:, 1]] = 1.0
        for s in range(MAX_UAVS):
            valid = s < n
            if not valid.any():
                break
            p = pos[valid, s].astype(np.int64)
            np.add.at(obs, (rows[valid], 2, p[:, 0], p[:, 1]), 1.0)
        return obs


# ----------------------------------------------------------------------------- episodes
class EpsilonGreedy:
    """A model's greedy actions with probability ``1 - epsilon``, else a random move
    (``predict`` as SB3's, for :func:`sb3_mun.evaluation.rollout.rollout_many`).

    :param model: an SB3 model
    :param epsilon: probability of a random move
    :param rng: random generator
    """

    def __init__(self, model, epsilon: float, rng: np.random.Generator) -> None:
        self.model = model
        self.epsilon = epsilon
        self.rng = rng
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(self, observation: np.ndarray, state=None, episode_start=None, deterministic: bool = True):
        actions, _ = self.model.predict(observation, deterministic=True)
        actions = np.array(actions, copy=True)
        noise = self.rng.random(actions.shape) < self.epsilon
        actions[noise] = self.rng.integers(self.action_space.n, size=int(noise.sum()))
        return actions, None


def rollin_episode(targets: np.ndarray, start: np.ndarray, steps: int, grid_m: int,
                   rng: np.random.Generator, epsilon: float) -> Tuple[np.ndarray, np.ndarray]:
    """States and labels of one episode flown along the teacher's moves (with random moves).

    :param targets: ``(I, 2)`` the teacher's placement
    :param start: ``(I, 2)`` start positions
    :param steps: moves per episode
    :param grid_m: intersections per side
    :param rng: random generator
    :param epsilon: probability of a random move per UAV and step
    :return: ``(positions (T + 1, I, 2), labels (T + 1, I, 5))``
    """
    pos = np.asarray(start, dtype=np.int64)
    positions, labels = [], []
    for _ in range(steps + 1):
        lab = move_labels(pos, targets, grid_m)
        positions.append(pos)
        labels.append(lab)
        pos = apply_moves(pos, follow_labels(pos, lab, rng, epsilon), grid_m)
    return np.stack(positions), np.stack(labels)


def rollouts_by_uav_count(policy, cfg: MUNConfig, uds: Sequence[np.ndarray], counts: Sequence[int],
                          starts: Sequence[np.ndarray], **kwargs: Any
                          ) -> Iterator[Tuple[List[int], List[Any]]]:
    """Episodes of UDs flown by different UAV counts: one batched
    :func:`sb3_mun.evaluation.rollout.rollout_many` per count, in ascending count order.

    :param policy: an SB3 model (or a wrapper with ``predict``)
    :param cfg: the model's scenario; ``n_uavs`` is set per count
    :param uds: UDs ``(U_k, 2)`` (m)
    :param counts: UAV count of each UD
    :param starts: start positions of each UD
    :param kwargs: further arguments of ``rollout_many``
    :return: per count, ``(indices of its UDs, their episodes)``
    """
    from sb3_mun.evaluation.rollout import rollout_many

    for k in sorted(set(counts)):
        idx = [j for j, c in enumerate(counts) if c == k]
        yield idx, rollout_many(policy, dataclasses.replace(cfg, n_uavs=k), [uds[j] for j in idx],
                                start_positions=[starts[j] for j in idx], **kwargs)


# ----------------------------------------------------------------------------- validation
@dataclass
class ValidationSet:
    """Fixed stream UDs (``"val"`` split) with their UAV counts and best-known served users.

    :param uds: UDs ``(U_k, 2)`` (m)
    :param n_uavs: UAV count of each
    :param best_known: best-known served users of each
    :param starts: distinct start positions of each
    """

    uds: List[np.ndarray]
    n_uavs: List[int]
    best_known: List[int]
    starts: List[np.ndarray]

    @classmethod
    def make(cls, cfg: MUNConfig, n_uds: int, counts: Sequence[int], seed: int = 0, cache=None,
             n_jobs: int = 1) -> "ValidationSet":
        """``n_uds`` stream UDs of the validation split, UAV counts in turn.

        :param cfg: the scenario (physics, grid)
        :param n_uds: UDs
        :param counts: UAV counts, assigned in turn
        :param seed: stream seed
        :param cache: baseline cache for the best-known placements
        :param n_jobs: processes for them
        """
        uds, ns, starts = [], [], []
        for k in range(n_uds):
            rng = stream_rng(seed, "val", k)
            users, _ = sample_stream_ud(rng, cfg, min_users=max(counts))
            uds.append(users)
            ns.append(int(counts[k % len(counts)]))
            starts.append(random_start_positions(rng, ns[-1], cfg.grid_m))
        served: List[int] = []
        teacher_positions_many(uds, ns, cfg, n_jobs=n_jobs, cache=cache,
                               max_restarts=BEST_KNOWN_RESTARTS, served=served)
        return cls(uds, ns, served, starts)

    def score(self, policy, cfg: MUNConfig) -> Dict[str, float]:
        """The greedy policy's final served users over the best known, overall and per count.

        :param policy: an SB3 model (or a wrapper with ``predict``)
        :param cfg: the model's scenario (observation fields); ``n_uavs`` is set per UD
        """
        out: Dict[str, float] = {}
        served_all, best_all, per_count = [], [], []
        for idx, eps in rollouts_by_uav_count(policy, cfg, self.uds, self.n_uavs, self.starts):
            served = [e.final_served for e in eps]
            best = [self.best_known[j] for j in idx]
            frac = float(np.sum(served) / max(np.sum(best), 1))
            out[f"frac_best_known_{self.n_uavs[idx[0]]}uav"] = frac
            per_count.append(frac)
            served_all += served
            best_all += best
        out["frac_best_known"] = float(np.mean(per_count))
        out["served_final"] = float(np.mean(served_all))
        out["best_known"] = float(np.mean(best_all))
        return out


class ValidationLog:
    """Validations of a run: ``evaluations.jsonl`` (rewritten atomically), ``best_model.zip``
    on each new best ``frac_best_known``, TensorBoard scalars under ``eval/``.

    :param run_dir: the run folder
    :param logger: an SB3 logger, or ``None``
    :param verbose: 1: a line per validation
    """

    def __init__(self, run_dir: Path, logger=None, verbose: int = 1) -> None:
        self.run_dir = Path(run_dir)
        self.logger = logger
        self.verbose = verbose
        self.evaluations: List[Dict[str, float]] = []
        self.best = -math.inf

    def record(self, model, row: Dict[str, float], step: int) -> Dict[str, float]:
        """Log one validation (``row`` with ``frac_best_known`` and ``wall_s``) of ``model``.

        :param model: the model validated (saved if it is the best so far)
        :param row: the validation's values
        :param step: x-axis of the TensorBoard scalars
        """
        if row["frac_best_known"] > self.best:
            self.best = row["frac_best_known"]
            atomic_write_with(self.run_dir / "best_model.zip", lambda p: model.save(p), suffix=".zip")
        row["best_frac_best_known"] = self.best
        self.evaluations.append(row)
        atomic_write_text(self.run_dir / "evaluations.jsonl",
                          "".join(json.dumps(r) + "\n" for r in self.evaluations))
        if self.logger is not None:
            for key, value in row.items():
                self.logger.record(f"eval/{key}", value)
            self.logger.dump(step)
        if self.verbose:
            print(f"[{row['wall_s'] / 60:5.1f} min] {100 * row['frac_best_known']:.1f} % of best known "
                  f"on the validation UDs (best {100 * self.best:.1f} %)", flush=True)
        return row


# ----------------------------------------------------------------------------- training
def multilabel_loss(q_values: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """``-log sum_{a correct} softmax(q)_a``, averaged over the batch.

    :param q_values: ``(B, A)``
    :param labels: ``(B, A)`` bool, at least one ``True`` per row
    """
    masked = q_values.masked_fill(~labels, float("-inf"))
    return (torch.logsumexp(q_values, dim=1) - torch.logsumexp(masked, dim=1)).mean()


def make_general_model(cfg: MUNConfig, extractor_kwargs: Dict[str, Any], seed: int, device: str = "cpu",
                       dqn_kwargs: Optional[Dict[str, Any]] = None, env=None):
    """An SB3 DQN with the ResNet Q-network, for the general policy's observation space.

    :param cfg: the model's scenario (its ``n_uavs`` sets the space's bound of channel 2)
    :param extractor_kwargs: :class:`~sb3_mun.policies.ResNetExtractor` arguments
    :param seed: seed
    :param device: torch device
    :param dqn_kwargs: other DQN arguments
    :param env: the training env (default: a one-copy vec env of ``cfg``, for the spaces)
    """

    from sb3_mun.dqn.dqn import MUNDQN, intended_dqn_warnings
    from sb3_mun.envs.vec_env import make_vec_env
    from sb3_mun.policies import ResNetExtractor

    env = env if env is not None else make_vec_env(cfg, n_envs=1, seed=seed)
    kwargs = dict(buffer_size=1, learning_starts=0)
    kwargs.update(dqn_kwargs or {})
    policy_kwargs = dict(features_extractor_class=ResNetExtractor,
                         features_extractor_kwargs=dict(extractor_kwargs), normalize_images=False)
    with intended_dqn_warnings():
        return MUNDQN("CnnPolicy", env, seed=seed, device=device, policy_kwargs=policy_kwargs,
                      verbose=0, **kwargs)


@dataclass
class ImitationResult:
    """What :func:`train_imitation` left behind.

    :param run_dir: the run folder
    :param best_model: ``best_model.zip`` (best validation score)
    :param final_model: ``final_model.zip``
    :param evaluations: one dict per validation
    :param wall_s: wall time (s)
    :param label_s: wall time spent collecting data: the rounds' rollouts, teacher placements
        and labels (s)
    """

    run_dir: Path
    best_model: Path
    final_model: Path
    evaluations: List[Dict[str, float]] = field(default_factory=list)
    wall_s: float = 0.0
    label_s: float = 0.0


def train_imitation(model, cfg: MUNConfig, icfg: ImitationConfig, run_dir: Path, seed: int = 0,
                    cache=None, logger=None, val: Optional[ValidationSet] = None,
                    on_eval: Optional[Callable[[Dict[str, float]], None]] = None,
                    verbose: int = 1) -> ImitationResult:
    """Teacher-guided training (DAgger) of ``model``'s Q-network (see the module docstring).

    :param model: an SB3 DQN (:func:`make_general_model`)
    :param cfg: the model's scenario (observation fields, physics, grid)
    :param icfg: the loop's settings
    :param run_dir: folder of ``best_model.zip``, ``final_model.zip``, ``evaluations.jsonl``
    :param seed: seed of the stream's UDs, starts, minibatches and symmetries
    :param cache: baseline cache for the teacher's placements
    :param logger: an SB3 logger (TensorBoard / CSV), or ``None``
    :param val: the validation set (default: :meth:`ValidationSet.make` of ``icfg``)
    :param on_eval: called with each validation's row
    :param verbose: 1: a line per validation
    """
    t0 = time.time()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    budget_s = 60.0 * icfg.max_minutes
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(0xDA6,)))
    torch.manual_seed(seed)
    if val is None:
        val = ValidationSet.make(cfg, icfg.n_val_uds, icfg.n_uavs, seed=0, cache=cache, n_jobs=icfg.n_jobs)
    policy = model.policy
    q_net = model.q_net
    optimizer = torch.optim.Adam(q_net.parameters(), lr=icfg.learning_rate, weight_decay=icfg.weight_decay)
    gather, perm = symmetry_tables(cfg.grid_m, model.device)
    data = LabelledStates(cfg.grid_m, icfg.max_samples)
    label_s = 0.0
    ud_counter = 0
    last_eval = -math.inf
    round_no = 0
    n_updates = 0

    log = ValidationLog(run_dir, logger, verbose)

    def evaluate() -> None:
        policy.set_training_mode(False)
        row = {"round": round_no, "updates": n_updates, "samples": len(data),
               "wall_s": round(time.time() - t0, 2), "label_s": round(label_s, 2),
               **val.score(model, cfg)}
        log.record(model, row, n_updates)
        if on_eval is not None:
            on_eval(row)

    while True:
        # ---- collect: fresh stream UDs, their teacher placements, labelled states
        t_lab = time.time()
        n_new = icfg.first_round_uds if round_no == 0 else icfg.uds_per_round
        uds, counts, starts = [], [], []
        for _ in range(n_new):
            r = stream_rng(seed, "train", ud_counter)
            ud_counter += 1
            users, _ = sample_stream_ud(r, cfg, min_users=max(icfg.n_uavs))
            uds.append(users)
            counts.append(int(icfg.n_uavs[int(r.integers(len(icfg.n_uavs)))]))
            starts.append(random_start_positions(r, counts[-1], cfg.grid_m))
        targets = teacher_positions_many(uds, counts, cfg, n_jobs=icfg.n_jobs, cache=cache,
                                         max_restarts=icfg.teacher_restarts)
        maps = [data.add_map(observation_map(u, cfg)[0]) for u in uds]
        if round_no == 0:
            for j in range(n_new):
                pos, lab = rollin_episode(targets[j], starts[j], cfg.episode_steps, cfg.grid_m, rng,
                                          icfg.epsilon_rollin)
                data.add_episode(maps[j], pos, lab)
        else:
            policy.set_training_mode(False)
            explorer = EpsilonGreedy(model, icfg.epsilon_rollout, rng)
            for idx, eps in rollouts_by_uav_count(explorer, cfg, uds, counts, starts, stop_on_cycle=False):
                for j, e in zip(idx, eps):
                    lab = np.stack([move_labels(p, targets[j], cfg.grid_m) for p in e.positions])
                    data.add_episode(maps[j], e.positions, lab)
        label_s += time.time() - t_lab
        # ---- learn
        policy.set_training_mode(True)
        for _ in range(icfg.gradient_steps):
            frac = min(1.0, (time.time() - t0) / budget_s)
            lr = icfg.learning_rate * (1.0 - (1.0 - icfg.final_lr_fraction) * frac)
            for group in optimizer.param_groups:
                group["lr"] = lr
            obs_np, lab_np = data.sample(icfg.batch_size, rng)
            obs = torch.as_tensor(obs_np, device=model.device)
            lab = torch.as_tensor(lab_np, device=model.device)
            if icfg.symmetry_augment:
                g = int(rng.integers(len(ELEMENTS)))
                elements = torch.full((len(obs),), g, dtype=torch.long, device=model.device)
                obs = transform_observations(obs, gather, elements)
                # move a seen under g is move perm[g][a]: label of the transformed state
                lab = torch.zeros_like(lab).index_copy_(1, perm[g], lab)
            loss = multilabel_loss(q_net(obs), lab)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(q_net.parameters(), 10.0)
            optimizer.step()
            n_updates += 1
            if time.time() - t0 >= budget_s:
                break
        if logger is not None:
            logger.record("train/loss", float(loss.item()))
            logger.record("train/learning_rate", lr)
            logger.record("train/samples", len(data))
            logger.record("train/label_s", label_s)
            logger.dump(n_updates)
        done = time.time() - t0 >= budget_s
        if done or time.time() - last_eval >= icfg.eval_every_s:
            last_eval = time.time()
            evaluate()
        if done:
            break
        round_no += 1
    # the target network follows (it is unused here, but a later DQN fine-tuning starts from it)
    model.q_net_target.load_state_dict(q_net.state_dict())
    final = run_dir / "final_model.zip"
    atomic_write_with(final, lambda p: model.save(p), suffix=".zip")
    return ImitationResult(run_dir, run_dir / "best_model.zip", final, log.evaluations,
                           wall_s=time.time() - t0, label_s=label_s)

"""Teacher-guided training of the general policy: DAgger on the shared Q-network.

One SB3 DQN Q-network (:class:`~sb3_mun.policies.ResNetExtractor` body), shared by every UAV,
learns to pick the teacher's moves (:mod:`sb3_mun.placements.teacher`) from each UAV's own 3-channel
state; execution stays distributed and greedy (``argmax`` of the Q-values, as any MA-CDQL
model), and the result is an ordinary model zip that :func:`sb3_mun.evaluation.loading.load_model`
and ``evaluate.py`` take.

The loop, within a wall-time budget:

1. **Roll-in** (round 0): fresh UDs of the broad stream
   (:func:`sb3_mun.uds.stream.sample_stream_ud`) on the training scenarios
   (:mod:`sb3_mun.imitation.scenarios`: grids, or city scenes under their radio maps), each
   flown by a random UAV count (2-6 per km^2) from distinct random starts along the
   teacher's moves, with random moves mixed in (``epsilon_rollin``), so that states off the teacher's paths are seen too.
2. **DAgger rounds**: fresh UDs flown by the current policy (greedy, ``epsilon_rollout``
   random moves, each UD's from its own generator: :mod:`sb3_mun.imitation.collect`, which
   shares the episodes out like the teacher's placements); every visited state is labelled
   with the teacher's correct moves and added to the aggregated data set (the oldest samples
   leave it beyond ``max_samples``).
3. After each round, ``gradient_steps`` minibatch updates of a multi-label cross-entropy on
   the Q-values seen as logits, ``-log sum_{a correct} softmax(Q(s))_a``, each minibatch
   under a random one of the square's 8 symmetries (states and moves transformed together).
4. Every ``eval_every_s`` seconds: the greedy policy on a fixed validation set of stream UDs
   (never the benchmark's test pools), scored as served users over the best known; the best
   is saved as ``best_model.zip``.
5. After each round, a checkpoint (``checkpoints/``: the model, the data set, the optimizer
   and the random states): a stopped run continues from its last round
   (:meth:`DAgger.restore`).
"""

from __future__ import annotations

import json
import math
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import torch

from sb3_mun.common.files import atomic_write_bytes, atomic_write_text, atomic_write_with
from sb3_mun.common.progress import Progress
from sb3_mun.common.runner import Engine
from sb3_mun.common.run_folder import LATEST_CHECKPOINT, latest_checkpoint
from sb3_mun.common.signals import interrupt_of
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import apply_moves
from sb3_mun.core.observation import observation_map, observation_shape
from sb3_mun.evaluation.validation import ValidationLog, ValidationSet
from sb3_mun.imitation.collect import Flights, policy_positions
from sb3_mun.imitation.config import ImitationConfig
from sb3_mun.imitation.dataset import LabelledStates
from sb3_mun.imitation.scenarios import draw_training_ud, training_scenarios
from sb3_mun.placements.teacher import follow_labels, move_labels, teacher_positions_many
from sb3_mun.policies.symmetry import ELEMENTS, symmetry_tables, transform_observations
from sb3_mun.uds import stream_rng


# ----------------------------------------------------------------------------- episodes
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


# ----------------------------------------------------------------------------- training
def multilabel_loss(q_values: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """``-log sum_{a correct} softmax(q)_a``, averaged over the batch.

    :param q_values: ``(B, A)``
    :param labels: ``(B, A)`` bool, at least one ``True`` per row
    """
    masked = q_values.masked_fill(~labels, float("-inf"))
    return (torch.logsumexp(q_values, dim=1) - torch.logsumexp(masked, dim=1)).mean()


@dataclass
class ImitationResult:
    """What :meth:`DAgger.train` left behind.

    :param run_dir: the run folder
    :param best_model: ``best_model.zip`` (best validation score)
    :param final_model: ``final_model.zip``
    :param evaluations: one dict per validation (of the whole run, a resumed one included)
    :param wall_s: wall time of the whole run, a resumed one included (s)
    :param label_s: wall time spent collecting data: the rounds' rollouts, teacher placements
        and labels (s)
    :param rounds: rounds completed
    """

    run_dir: Path
    best_model: Path
    final_model: Path
    evaluations: List[Dict[str, float]] = field(default_factory=list)
    wall_s: float = 0.0
    label_s: float = 0.0
    rounds: int = 0


class DAgger:
    """Teacher-guided training (DAgger) of ``model``'s Q-network (see the module docstring).

    :param model: an SB3 DQN (:func:`~sb3_mun.dqn.dqn.build_dqn`)
    :param cfg: the model's scenario (observation fields, physics, grid)
    :param icfg: the loop's settings
    :param run_dir: folder of ``best_model.zip``, ``final_model.zip``, ``evaluations.jsonl``
        and ``checkpoints/``
    :param seed: seed of the stream's UDs, starts, minibatches and symmetries
    :param cache: baseline cache for the teacher's placements
    :param logger: an SB3 logger (TensorBoard / CSV), or ``None``
    :param val: the validation set (default: :meth:`ValidationSet.make` of ``icfg``)
    :param on_eval: called with each validation's row; ``False`` from it ends the run after
        that round (as the wall-time budget does)
    :param verbose: 1: a line per validation, and the labelling's progress
    :param progress_bar: the labelling's progress as a bar on a terminal (else plain lines)
    :param started_at: when this process's part of the run started (``time.time()``; default:
        now), so that the budget counts what came before the loop (the validation set)
    """

    def __init__(self, model, cfg: MUNConfig, icfg: ImitationConfig, run_dir: Path, seed: int = 0,
                 cache=None, logger=None, val: Optional[ValidationSet] = None,
                 on_eval: Optional[Callable[[Dict[str, float]], Optional[bool]]] = None, verbose: int = 1,
                 progress_bar: bool = True, started_at: Optional[float] = None) -> None:
        self.model, self.cfg, self.icfg, self.seed = model, cfg, icfg, seed
        self.verbose, self.progress_bar = verbose, progress_bar
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.cache, self.logger, self.on_eval = cache, logger, on_eval
        self.budget_s = 60.0 * icfg.max_minutes
        self.rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(0xDA6,)))
        torch.manual_seed(seed)
        self.scenarios = training_scenarios(cfg, icfg)
        self.val = val if val is not None else ValidationSet.make(
            cfg, icfg.n_val_uds, icfg.n_uavs, seed=0, cache=cache, n_jobs=icfg.n_jobs,
            scenarios=self.scenarios if icfg.radio_maps else None)
        self.optimizer = torch.optim.Adam(model.q_net.parameters(), lr=icfg.learning_rate,
                                          weight_decay=icfg.weight_decay)
        self.max_uavs = max(max(icfg.fleet_sizes(s.grid_cells, s.cell_m)) for s in self.scenarios)
        self.gather, self.perm = symmetry_tables(observation_shape(cfg)[1], model.device)
        self.data = LabelledStates(cfg, icfg.max_samples, self.max_uavs)
        self.log = ValidationLog(self.run_dir, logger, verbose)
        self.label_s = 0.0
        self.ud_counter = 0
        self.round_no = 0
        self.n_updates = 0
        self.last_eval_s = -math.inf
        self._elapsed_before = 0.0  # wall time of the run before this process (a resumed run)
        self._t0 = time.time() if started_at is None else float(started_at)

    # ------------------------------------------------------------------ time
    def elapsed_s(self) -> float:
        """Wall time of the run so far (s), a resumed run's earlier part included."""
        return self._elapsed_before + time.time() - self._t0

    # ------------------------------------------------------------------ checkpoints
    @property
    def checkpoint_dir(self) -> Path:
        """``<run_dir>/checkpoints``."""
        return (self.run_dir / LATEST_CHECKPOINT).parent

    def save_checkpoint(self) -> Path:
        """Save what the next round needs: ``model_round_<r>.zip``, ``dataset_round_<r>.npz`` and
        ``state_round_<r>.pkl`` (optimizer, random states, counters), then ``latest.json``
        naming them (each file written atomically, the index last, older rounds removed).

        :return: the index file
        """
        d = self.checkpoint_dir
        latest = self.run_dir / LATEST_CHECKPOINT
        d.mkdir(parents=True, exist_ok=True)
        r = self.round_no
        names = {"model": f"model_round_{r}.zip", "dataset": f"dataset_round_{r}.npz",
                 "state": f"state_round_{r}.pkl"}
        atomic_write_with(d / names["model"], lambda p: self.model.save(p), suffix=".zip")
        atomic_write_with(d / names["dataset"], self.data.save, suffix=".npz")
        state = {"optimizer": self.optimizer.state_dict(), "rng": self.rng.bit_generator.state,
                 "torch_rng": torch.get_rng_state(), "label_s": self.label_s, "ud_counter": self.ud_counter,
                 "round": self.round_no, "n_updates": self.n_updates, "elapsed_s": self.elapsed_s(),
                 "last_eval_s": self.last_eval_s}
        atomic_write_bytes(d / names["state"], pickle.dumps(state))
        atomic_write_text(latest, json.dumps({**names, "method": "teacher", "round": r,
                                                  "timesteps": self.n_updates}))
        for old in d.glob("*_round_*"):
            if old.name not in names.values():
                old.unlink(missing_ok=True)
        return latest

    def restore(self, entry: Dict[str, Any]) -> None:
        """Continue from a checkpoint (:func:`teacher_checkpoint`): the data set, the optimizer,
        the random states, the counters and the validations so far. The model itself is the
        checkpoint's ``model`` zip, loaded by the caller.

        :param entry: the checkpoint's files
        """
        with open(entry["state"], "rb") as f:
            state = pickle.load(f)  # written by save_checkpoint of this run
        self.optimizer.load_state_dict(state["optimizer"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.label_s, self.ud_counter = float(state["label_s"]), int(state["ud_counter"])
        self.round_no, self.n_updates = int(state["round"]), int(state["n_updates"])
        self.last_eval_s = float(state["last_eval_s"])
        self._elapsed_before = float(state["elapsed_s"])
        self.data = LabelledStates.load(entry["dataset"], self.cfg, self.icfg.max_samples, self.max_uavs)
        self.log.restore(updates=self.n_updates)

    # ------------------------------------------------------------------ the loop
    def evaluate(self) -> bool:
        """Validate the greedy policy now; ``False`` when ``on_eval`` asks to stop."""
        self.model.policy.set_training_mode(False)
        row = {"round": self.round_no, "updates": self.n_updates, "samples": len(self.data),
               "wall_s": round(self.elapsed_s(), 2), "label_s": round(self.label_s, 2),
               **self.val.score(self.model, self.cfg)}
        self.log.record(self.model, row, self.n_updates)
        return self.on_eval is None or self.on_eval(row) is not False

    def collect(self) -> None:
        """One round's data: fresh stream UDs (each on a scenario of
        :func:`~sb3_mun.imitation.scenarios.training_scenarios`, a grid of ``grid_cells`` or a
        scene of ``radio_maps``, with a fleet of :meth:`ImitationConfig.fleet_sizes`), their
        teacher placements, labelled states. After
        round 0, the round's episodes of the current policy are flown first, all at once
        (:func:`sb3_mun.imitation.collect.policy_positions`), then labelled in chunks."""
        icfg = self.icfg
        t_lab = time.time()
        n_new = icfg.first_round_uds if self.round_no == 0 else icfg.uds_per_round
        groups: Dict[int, Tuple[MUNConfig, List[np.ndarray], List[int], List[np.ndarray], List[int]]] = {}
        for _ in range(n_new):
            ud = draw_training_ud(stream_rng(self.seed, "train", self.ud_counter), self.scenarios, icfg)
            if ud.scenario not in groups:
                groups[ud.scenario] = (self.scenarios[ud.scenario], [], [], [], [])
            _, uds, counts, starts, indices = groups[ud.scenario]
            uds.append(ud.users)
            counts.append(ud.n_uavs)
            starts.append(ud.start)
            indices.append(self.ud_counter)
            self.ud_counter += 1
        engine = Engine(icfg.n_jobs)  # (a Ray cluster when sb3_mun.common.runner.use_ray set one)
        grids = sorted(groups)
        flown = None
        if self.round_no > 0 and not (self.out_of_budget() and len(self.data)):  # (else none labelled below)
            flown = dict(zip(grids, policy_positions(self.model, [
                Flights(groups[g][0], tuple(groups[g][1]), tuple(groups[g][2]), tuple(groups[g][3]),
                        tuple(groups[g][4]), self.seed, icfg.epsilon_rollout) for g in grids], engine)))
        progress = Progress(n_new, f"round {self.round_no}: labelling", bar=self.progress_bar,
                            enabled=self.verbose > 0)
        chunk = max(2, 2 * engine.workers)
        for g in grids:
            cfg_g, uds, counts, starts, _ = groups[g]
            # in chunks of UDs, so that the budget holds inside a round: the UDs beyond it are left
            for lo in range(0, len(uds), chunk):
                if self.out_of_budget() and len(self.data):
                    progress.close("stopped: the time budget is spent")
                    self.label_s += time.time() - t_lab
                    return
                sl = slice(lo, lo + chunk)
                self._label(cfg_g, uds[sl], counts[sl], starts[sl], None if flown is None else flown[g][sl])
                progress.update(len(uds[sl]), **self._progress_notes())
        progress.close()
        self.label_s += time.time() - t_lab

    def _label(self, cfg_g: MUNConfig, uds: List[np.ndarray], counts: List[int], starts: List[np.ndarray],
               flown: Optional[List[np.ndarray]]) -> None:
        """Teacher placements and labelled states of some UDs of one scenario: the roll-in's
        episodes toward the targets in round 0, the policy's episodes (``flown``: their
        positions) after."""
        icfg = self.icfg
        targets = teacher_positions_many(uds, counts, cfg_g, n_jobs=icfg.n_jobs, cache=self.cache,
                                         max_restarts=icfg.teacher_restarts)
        maps = [self.data.add_map(observation_map(u, cfg_g)[0]) for u in uds]
        if flown is None:
            for j in range(len(uds)):
                pos, lab = rollin_episode(targets[j], starts[j], cfg_g.episode_steps, cfg_g.grid_m, self.rng,
                                          icfg.epsilon_rollin)
                self.data.add_episode(maps[j], pos, lab)
            return
        for j, positions in enumerate(flown):
            lab = np.stack([move_labels(p, targets[j], cfg_g.grid_m) for p in positions])
            self.data.add_episode(maps[j], positions, lab)

    def out_of_budget(self) -> bool:
        """Whether the wall-time budget is spent."""
        return self.elapsed_s() >= self.budget_s

    def _progress_notes(self) -> Dict[str, str]:
        left = max(0.0, self.budget_s - self.elapsed_s()) / 60
        notes = {"budget left": f"{left:.1f} min"}
        if self.log.evaluations:
            notes["last validation"] = f"{100 * self.log.evaluations[-1]['frac_best_known']:.1f} %"
        return notes

    def learn(self) -> Tuple[float, float]:
        """The round's minibatch updates; returns the last ``(loss, learning rate)``."""
        icfg, model, rng = self.icfg, self.model, self.rng
        q_net = model.q_net
        model.policy.set_training_mode(True)
        loss, lr = torch.zeros(()), icfg.learning_rate
        for _ in range(icfg.gradient_steps):
            frac = min(1.0, self.elapsed_s() / self.budget_s)
            lr = icfg.learning_rate * (1.0 - (1.0 - icfg.final_lr_fraction) * frac)
            for group in self.optimizer.param_groups:
                group["lr"] = lr
            obs_np, lab_np = self.data.sample(icfg.batch_size, rng)
            obs = torch.as_tensor(obs_np, device=model.device)
            lab = torch.as_tensor(lab_np, device=model.device)
            if icfg.symmetry_augment:
                g = int(rng.integers(len(ELEMENTS)))
                elements = torch.full((len(obs),), g, dtype=torch.long, device=model.device)
                obs = transform_observations(obs, self.gather, elements)
                # move a seen under g is move perm[g][a]: label of the transformed state
                lab = torch.zeros_like(lab).index_copy_(1, self.perm[g], lab)
            loss = multilabel_loss(q_net(obs), lab)
            self.optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(q_net.parameters(), 10.0)
            self.optimizer.step()
            self.n_updates += 1
            if self.elapsed_s() >= self.budget_s:
                break
        return float(loss.item()), lr

    def train(self) -> ImitationResult:
        """Rounds until the wall-time budget is spent (or ``on_eval`` stops the run), a
        checkpoint after each; then ``final_model.zip``. Ctrl-C (or SIGTERM turned into an
        interrupt) saves ``final_model.zip`` first; the last round's checkpoint is on disk."""
        final = self.run_dir / "final_model.zip"
        try:
            while True:
                self.collect()
                loss, lr = self.learn()
                if self.logger is not None:
                    self.logger.record("train/loss", loss)
                    self.logger.record("train/learning_rate", lr)
                    self.logger.record("train/samples", len(self.data))
                    self.logger.record("train/label_s", self.label_s)
                    self.logger.dump(self.n_updates)
                done = self.elapsed_s() >= self.budget_s
                go_on = True
                if done or self.elapsed_s() - self.last_eval_s >= self.icfg.eval_every_s:
                    self.last_eval_s = self.elapsed_s()
                    go_on = self.evaluate()
                self.round_no += 1
                self.save_checkpoint()
                if done or not go_on:
                    break
        except (KeyboardInterrupt, SystemError) as exc:
            interrupt = interrupt_of(exc)
            if interrupt is None:
                raise
            atomic_write_with(final, lambda p: self.model.save(p), suffix=".zip")
            raise interrupt from None
        # the target network follows (it is unused here, but a later DQN fine-tuning starts from it)
        self.model.q_net_target.load_state_dict(self.model.q_net.state_dict())
        atomic_write_with(final, lambda p: self.model.save(p), suffix=".zip")
        return ImitationResult(self.run_dir, self.run_dir / "best_model.zip", final, self.log.evaluations,
                               wall_s=self.elapsed_s(), label_s=self.label_s, rounds=self.round_no)


def teacher_checkpoint(run_dir: Path) -> Optional[Dict[str, Any]]:
    """The last checkpoint of a teacher-guided run (:func:`~sb3_mun.common.run_folder.latest_checkpoint`
    of one saved by :meth:`DAgger.save_checkpoint`), or ``None``.

    :param run_dir: the run folder
    """
    entry = latest_checkpoint(run_dir)
    return entry if entry is not None and entry.get("method") == "teacher" else None

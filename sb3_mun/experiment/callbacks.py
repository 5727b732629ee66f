"""SB3 callbacks: connectivity logging, evaluation on a held-out pool, validation on stream UDs
in wall time, atomic checkpoints, a wall-time budget.

TensorBoard tags (``tensorboard --logdir runs/``):

- ``connectivity/served_final``, ``connectivity/served_mean``: users served at the last step
  of each finished training episode, and averaged over its steps (mean over the env copies
  that finished at that step);
- ``connectivity/kmeans``, ``connectivity/ratio_vs_kmeans``: the K-means baseline's served
  users on the same UDs, and served_final / kmeans;
- ``eval/served_final``, ``eval/served_mean``, ``eval/kmeans``, ``eval/ratio_vs_kmeans``,
  ``eval/best_served_final``: deterministic greedy policy on the evaluation pool (validation UDs);
- ``eval/deployment``: image of one evaluation UD (users, heatmap, UAVs, coverage circles);
- SB3's own ``rollout/ep_rew_mean`` (per UAV, paper reward units), ``train/loss``, ...
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Image
from threadpoolctl import threadpool_limits

from sb3_mun.common.files import atomic_write_text, atomic_write_with, read_jsonl
from sb3_mun.common.run_folder import LATEST_CHECKPOINT
from sb3_mun.config import MUNConfig
from sb3_mun.core.geometry import grid_to_xy
from sb3_mun.evaluation.rollout import rollout_many
from sb3_mun.evaluation.validation import ValidationLog, ValidationSet
from sb3_mun.placements.baselines import kmeans_positions, placement_served


class KMeansScores:
    """K-means baseline's served users per UD, computed once and cached in memory.

    :param cfg: the scenario
    :param pool: the UDs ``(n, U, 2)``; ``score(k)`` is the baseline on ``pool[k]``
    """

    def __init__(self, cfg: MUNConfig, pool: np.ndarray) -> None:
        self.cfg = cfg
        self.pool = pool
        self._cache: Dict[int, int] = {}

    def score(self, index: int) -> int:
        """Served users of the K-means placement on UD ``index``."""
        if index not in self._cache:
            users = self.pool[index]
            with threadpool_limits(1):  # sklearn's OpenMP threads are ~15x slower on 100 users
                pos = kmeans_positions(users, self.cfg)
            self._cache[index] = placement_served(users, pos, self.cfg, seed=index)
        return self._cache[index]


class ConnectivityCallback(BaseCallback):
    """Log served users of every finished training episode, against K-means on the same UD.

    Reads ``served_total`` and ``ud_index`` from the infos of UAV 0 of each env copy (at an
    episode end from ``info["final"]``, which SuperSuit's automatic reset leaves intact).

    :param n_uavs: UAVs per env copy: one count for all copies (sub-envs
        ``c * n_uavs ... (c + 1) * n_uavs - 1``), or one count per copy, in sub-env order
        (a mixed run of several UAV counts, :func:`~sb3_mun.envs.make_mixed_vec_env`)
    :param kmeans: K-means scores of the training pool (``None``: no baseline tags), or one
        per copy (the pool that copy draws from)
    :param verbose: verbosity
    """

    def __init__(self, n_uavs: Union[int, Sequence[int]],
                 kmeans: Union[None, KMeansScores, Sequence[Optional[KMeansScores]]] = None,
                 verbose: int = 0) -> None:
        super().__init__(verbose)
        self.n_uavs = n_uavs
        self.kmeans = kmeans
        self._sum: Optional[np.ndarray] = None
        self._len: Optional[np.ndarray] = None
        self._first: List[int] = []
        self._kmeans: List[Optional[KMeansScores]] = []
        self.history: List[Dict[str, float]] = []

    def _on_training_start(self) -> None:
        n_envs = self.training_env.num_envs
        if isinstance(self.n_uavs, (int, np.integer)):
            counts = [int(self.n_uavs)] * (n_envs // int(self.n_uavs))
        else:
            counts = [int(n) for n in self.n_uavs]
        if sum(counts) != n_envs:
            raise ValueError(f"n_uavs={self.n_uavs!r} covers {sum(counts)} sub-envs, the training env "
                             f"has {n_envs}")
        self._first = np.cumsum([0] + counts[:-1]).tolist()
        if self.kmeans is None or isinstance(self.kmeans, KMeansScores):
            self._kmeans = [self.kmeans] * len(counts)
        else:
            self._kmeans = list(self.kmeans)
            if len(self._kmeans) != len(counts):
                raise ValueError(f"kmeans has {len(self._kmeans)} entries for {len(counts)} env copies")
        self._sum = np.zeros(len(counts))
        self._len = np.zeros(len(counts))

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        dones = self.locals["dones"]
        finals, means, kms = [], [], []
        for c, first in enumerate(self._first):
            info = infos[first]
            done = bool(dones[first])
            # at an episode end SuperSuit has already reset the copy and merged the new
            # episode's infos over the last step's: the last step's values are in "final"
            step_info = info["final"] if done and "final" in info else info
            self._sum[c] += step_info.get("served_total", 0)
            self._len[c] += 1
            if done:
                finals.append(float(step_info["served_total"]))
                means.append(self._sum[c] / self._len[c])
                ud = step_info.get("ud_index")
                if self._kmeans[c] is not None and ud is not None:
                    kms.append(float(self._kmeans[c].score(int(ud))))
                self._sum[c] = 0.0
                self._len[c] = 0.0
        if finals:
            record = {"connectivity/served_final": float(np.mean(finals)),
                      "connectivity/served_mean": float(np.mean(means))}
            if kms and len(kms) == len(finals):
                record["connectivity/kmeans"] = float(np.mean(kms))
                record["connectivity/ratio_vs_kmeans"] = float(np.mean(finals) / max(np.mean(kms), 1e-9))
            for key, value in record.items():
                self.logger.record(key, value)
            self.logger.dump(self.num_timesteps)
            self.history.append({"timesteps": self.num_timesteps, **record})
        return True


class EvalConnectivityCallback(BaseCallback):
    """Every ``eval_freq`` timesteps, play the greedy policy on a held-out pool; keep the best.

    Saves ``best_model.zip`` (atomically) when the mean final served users improves, appends
    each evaluation to ``evaluations.jsonl`` and logs a deployment image.

    :param cfg: the scenario, or one per part of a mixed run (e.g. a 3-UAV and a 5-UAV one)
    :param pool: held-out UDs ``(n, U, 2)``, or one pool per scenario of ``cfg``; the mean is
        over all UDs of all parts
    :param eval_freq: timesteps between evaluations (SB3 timesteps: transitions over all UAVs)
    :param save_dir: folder of ``best_model.zip`` and ``evaluations.jsonl``
    :param seed: seed of the start positions
    :param log_image: log ``eval/deployment``
    :param callback_after_eval: a callback run after each evaluation (like SB3's
        ``EvalCallback``'s): its ``parent`` is this callback, so it reads
        ``parent.evaluations[-1]``; returning ``False`` stops training (an Optuna trial's pruning)
    :param verbose: verbosity
    """

    def __init__(self, cfg: Union[MUNConfig, Sequence[MUNConfig]],
                 pool: Union[np.ndarray, Sequence[np.ndarray]], eval_freq: int, save_dir: Path,
                 seed: int = 0, log_image: bool = True,
                 callback_after_eval: Optional[BaseCallback] = None, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.callback_after_eval = callback_after_eval
        if callback_after_eval is not None:
            callback_after_eval.parent = self
        if not (isinstance(eval_freq, int) and eval_freq >= 1):
            raise ValueError(f"eval_freq={eval_freq!r}: must be an int >= 1")
        cfgs = [cfg] if isinstance(cfg, MUNConfig) else list(cfg)
        pools = [pool] if isinstance(cfg, MUNConfig) else list(pool)
        if len(cfgs) != len(pools):
            raise ValueError(f"cfg has {len(cfgs)} scenarios and pool {len(pools)} pools: one pool each")
        self.parts = [(c, np.asarray(p), KMeansScores(c, np.asarray(p))) for c, p in zip(cfgs, pools)]
        self.cfg, self.pool, self.kmeans = self.parts[0]
        self.eval_freq = eval_freq
        self.save_dir = Path(save_dir)
        self.seed = seed
        self.log_image = log_image
        self.best_served = -np.inf
        self.last_eval_step = 0
        self.evaluations: List[Dict[str, float]] = []
        self._t0 = time.time()

    def _init_callback(self) -> None:
        if self.callback_after_eval is not None:
            self.callback_after_eval.init_callback(self.model)

    def _on_training_start(self) -> None:
        # the evaluations keep their schedule across a resume: every eval_freq of the run
        self.last_eval_step = 0
        # a resumed run: keep the best so far
        for row in read_jsonl(self.save_dir / "evaluations.jsonl"):
            self.evaluations.append(row)
            self.best_served = max(self.best_served, row["served_final"])
        if self.evaluations:  # wall_s counts the whole run's training time, across resumes
            self._t0 = time.time() - float(self.evaluations[-1]["wall_s"])
            self.last_eval_step = min(self.num_timesteps, int(self.evaluations[-1]["timesteps"]))

    def _on_step(self) -> bool:
        if self.num_timesteps - self.last_eval_step >= self.eval_freq:
            self.last_eval_step = self.num_timesteps
            self.evaluate()
            if self.callback_after_eval is not None:
                return self.callback_after_eval.on_step()
        return True

    def evaluate(self) -> Dict[str, float]:
        """Run the evaluation now, log it and save the best model."""
        episodes, kms = [], []
        for cfg, pool, kmeans in self.parts:
            episodes += rollout_many(self.model, cfg, list(pool), seed=self.seed)
            kms += [kmeans.score(k) for k in range(len(pool))]
        finals = np.array([e.final_served for e in episodes], dtype=float)
        means = np.array([e.mean_served for e in episodes], dtype=float)
        kms = np.array(kms, dtype=float)
        row = {"timesteps": int(self.num_timesteps), "wall_s": round(time.time() - self._t0, 2),
               "served_final": float(finals.mean()), "served_mean": float(means.mean()),
               "kmeans": float(kms.mean()), "ratio_vs_kmeans": float(finals.mean() / max(kms.mean(), 1e-9))}
        for key in ("served_final", "served_mean", "kmeans", "ratio_vs_kmeans"):
            self.logger.record(f"eval/{key}", row[key])
        if row["served_final"] > self.best_served:
            self.best_served = row["served_final"]
            atomic_write_with(self.save_dir / "best_model.zip", lambda p: self.model.save(p), suffix=".zip")
        self.logger.record("eval/best_served_final", float(self.best_served))
        if self.log_image:
            self.logger.record("eval/deployment", Image(self._deployment_image(episodes[0]), "HWC"),
                               exclude=("stdout", "log", "json", "csv"))
        self.logger.dump(self.num_timesteps)
        self.evaluations.append(row)
        log = self.save_dir / "evaluations.jsonl"
        previous = log.read_text() if log.exists() else ""
        atomic_write_text(log, previous + json.dumps(row) + "\n")
        if self.verbose:
            print(f"eval @ {row['timesteps']} steps: served {row['served_final']:.2f} "
                  f"(K-means {row['kmeans']:.2f}, best {self.best_served:.2f})")
        return row

    def _deployment_image(self, episode) -> np.ndarray:
        from matplotlib.figure import Figure

        from sb3_mun.core.heatmap import density_map
        from sb3_mun.envs.rendering import draw_deployment, figure_to_rgb

        fig = Figure(figsize=(4, 4), dpi=80)
        ax = fig.add_subplot()
        draw_deployment(ax, self.cfg, episode.users_xy, grid_to_xy(episode.positions[-1], self.cfg),
                        episode.serving, heatmap=density_map(episode.users_xy, self.cfg),
                        trajectories=grid_to_xy(episode.positions, self.cfg),
                        title=f"step {self.num_timesteps}: served {episode.final_served}")
        fig.tight_layout()
        return figure_to_rgb(fig)


class AtomicCheckpointCallback(BaseCallback):
    """Every ``save_freq`` timesteps save model + replay buffer atomically; keep the last ``keep``.

    Writes ``checkpoints/model_<steps>.zip`` and ``checkpoints/replay_buffer_<steps>.pkl``
    (each via a temporary file and ``os.replace``), then ``checkpoints/latest.json`` naming
    both: a run killed at any moment resumes from the last complete checkpoint. Only the
    newest replay buffer is kept (they are large).

    :param save_freq: timesteps between checkpoints
    :param save_dir: the run folder
    :param keep: checkpoints kept on disk
    :param save_replay_buffer: also save the replay buffer
    :param verbose: verbosity
    """

    def __init__(self, save_freq: int, save_dir: Path, keep: int = 2, save_replay_buffer: bool = True,
                 verbose: int = 0) -> None:
        super().__init__(verbose)
        if not (isinstance(save_freq, int) and save_freq >= 1):
            raise ValueError(f"save_freq={save_freq!r}: must be an int >= 1")
        self.save_freq = save_freq
        self.dir = Path(save_dir) / "checkpoints"
        self.keep = keep
        self.save_replay_buffer = save_replay_buffer
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.save_freq:
            self._last = self.num_timesteps
            self.save()
        return True

    def save(self) -> Optional[Path]:
        """Write a checkpoint now, labelled with the model's timesteps; return the model path.

        Before training has started (an interrupt while SB3 sets up ``learn``) the callback
        has no model yet: nothing is written and ``None`` returned (the run's previous
        checkpoint, if any, holds that state).
        """
        if getattr(self, "model", None) is None:
            return None
        steps = int(self.model.num_timesteps)
        model_path = self.dir / f"model_{steps}.zip"
        atomic_write_with(model_path, lambda p: self.model.save(p), suffix=".zip")
        entry = {"timesteps": steps, "model": model_path.name, "replay_buffer": None}
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            buffer_path = self.dir / f"replay_buffer_{steps}.pkl"
            atomic_write_with(buffer_path, lambda p: self.model.save_replay_buffer(p), suffix=".pkl")
            entry["replay_buffer"] = buffer_path.name
        atomic_write_text(self.dir / LATEST_CHECKPOINT.name, json.dumps(entry))
        self._prune(steps)
        return model_path

    def _prune(self, current: int) -> None:
        # replay buffers are large (~150 MB for 50k transitions): only the latest is kept
        for p in self.dir.glob("replay_buffer_*.pkl"):
            if p.name != f"replay_buffer_{current}.pkl":
                p.unlink()
        steps = sorted({int(p.stem.split("_")[-1]) for p in self.dir.glob("model_*.zip")})
        for old in steps[:-self.keep]:
            if old != current:
                (self.dir / f"model_{old}.zip").unlink(missing_ok=True)


class StopOnWallTime(BaseCallback):
    """Stop training after ``max_minutes`` of wall time (the run then saves as usual).

    :param max_minutes: wall-time budget of this ``learn`` call (minutes)
    :param started_at: when the budget started (``time.time()``; default: when training starts),
        e.g. when the run started, so that the setup before ``learn`` counts
    """

    def __init__(self, max_minutes: float, verbose: int = 0, started_at: Optional[float] = None) -> None:
        super().__init__(verbose)
        if not max_minutes > 0:
            raise ValueError(f"max_minutes={max_minutes!r}: must be > 0")
        self.max_s = 60.0 * max_minutes
        self.started_at = started_at
        self._t0 = 0.0

    def _on_training_start(self) -> None:
        self._t0 = time.time() if self.started_at is None else float(self.started_at)

    def _on_step(self) -> bool:
        return time.time() - self._t0 < self.max_s


class WallClockValidation(BaseCallback):
    """Validate an SB3 model every ``every_s`` wall seconds (as the teacher-guided loop does).

    :param val: the validation UDs
    :param cfg: the model's scenario
    :param log: where validations go (``best_model.zip``, ``evaluations.jsonl``)
    :param every_s: wall seconds between validations
    :param on_eval: called with each validation's row; ``False`` from it stops the run
    """

    def __init__(self, val: ValidationSet, cfg: MUNConfig, log: ValidationLog, every_s: float,
                 on_eval: Optional[Callable[[Dict[str, float]], Optional[bool]]] = None) -> None:
        super().__init__(0)
        self.val, self.cfg, self.log, self.every_s, self.on_eval = val, cfg, log, every_s, on_eval
        self._t0 = time.time()
        self._last = time.time()

    def _on_training_start(self) -> None:
        self._t0 = self._last = time.time()

    def _on_step(self) -> bool:
        if time.time() - self._last >= self.every_s:
            row = self.validate()
            return self.on_eval is None or self.on_eval(row) is not False
        return True

    def validate(self) -> Dict[str, float]:
        """Validate now."""
        self._last = time.time()
        row = {"timesteps": int(self.num_timesteps), "wall_s": round(time.time() - self._t0, 2),
               **self.val.score(self.model, self.cfg)}
        return self.log.record(self.model, row, int(self.num_timesteps))

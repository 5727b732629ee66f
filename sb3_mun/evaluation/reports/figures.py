"""Evaluation figures (matplotlib, Agg, PNG written atomically).

(a) :func:`deployment_figure`: final placements of one UD in a grid of panels, in the style of
    the paper's Fig. 4 (users coloured by serving UAV, coverage circles, the models' paths, UD
    heatmap underneath);
(b) :func:`convergence_figure`: the training curve of the paper's Fig. 3 from a run's
    TensorBoard events (served users per epoch of 150 episodes; the held-out evaluations);
(c) :func:`trajectory_figure`: the UAV paths of one episode and its served users per step;
(d) :func:`episode_gif`: one episode as an animated GIF (matplotlib's PillowWriter).

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state,
no display needed).
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_mun.common.files import PathLike, atomic_write_with
from sb3_mun.config import MUNConfig
from sb3_mun.core.association import associate
from sb3_mun.core.geometry import grid_to_xy
from sb3_mun.core.heatmap import density_map_per_move, ud_heatmap
from sb3_mun.envs.rendering import draw_deployment
from sb3_mun.evaluation.rollout import Episode

#: TensorBoard tag of the training curve, and of the held-out evaluations
TRAIN_TAG = "connectivity/served_final"
KMEANS_TAG = "connectivity/kmeans"
EVAL_TAG = "eval/served_final"
EVAL_KMEANS_TAG = "eval/kmeans"


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig, path: PathLike) -> Path:
    """Write a figure as PNG, atomically.

    :param fig: the matplotlib figure
    :param path: destination ``.png``
    """
    path = Path(path)
    atomic_write_with(path, lambda tmp: fig.savefig(tmp, format="png", bbox_inches="tight"),
                      suffix=".png")
    return path


def _heatmap(users_xy: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    return ud_heatmap(np.asarray(users_xy, dtype=np.float64), cfg.side_m, cfg.heatmap_n,
                      cfg.coh_r_m, cfg.broad_r, cfg.heatmap_iters)


def _paths_xy(positions: np.ndarray, cfg: MUNConfig) -> np.ndarray:
    """``(T + 1, I, 2)`` grid indices -> metres, UAVs spread a little so that paths shared by
    several UAVs stay visible."""
    traj = grid_to_xy(np.asarray(positions).reshape(-1, 2), cfg).reshape(np.shape(positions))
    n_uavs = traj.shape[1]
    offsets = (np.arange(n_uavs) - (n_uavs - 1) / 2) * 0.04 * cfg.cell_m
    return traj + offsets[None, :, None]


def deployment_figure(cfg: MUNConfig, users_xy: np.ndarray,
                      panels: Sequence[Tuple], path: PathLike,
                      title: Optional[str] = None, rng_seed: int = 0, columns: int = 4) -> Path:
    """Placements of one UD in a grid of panels, ``columns`` per row (the paper's Fig. 4).

    Each panel: the UD's heatmap (Algorithm 1 at ``cfg.heatmap_n`` pixels) underneath, users
    coloured by their serving UAV (grey crosses: unserved), UAVs with their coverage circles,
    and for a model its UAVs' paths (o: start); its title gets the served count.

    :param cfg: the scenario (its ``n_uavs`` need not match a panel's UAV count)
    :param users_xy: the UD ``(U, 2)`` (m)
    :param panels: ``(label, positions)`` with positions ``(I, 2)`` grid indices, or
        ``(label, positions, path)`` with the episode's positions ``(T + 1, I, 2)``
    :param path: destination ``.png``
    :param title: figure title
    :param rng_seed: RB seed under ``rb_model="random"``
    :param columns: panels per row (>= 1)
    """
    if not panels:
        raise ValueError("panels is empty: give at least one (label, positions)")
    if not (isinstance(columns, int) and columns >= 1):
        raise ValueError(f"columns={columns!r}: must be an int >= 1")
    users = np.asarray(users_xy, dtype=np.float64)
    heat = _heatmap(users, cfg)
    n = len(panels)
    ncols = min(columns, n)
    nrows = -(-n // ncols)
    height = 4.2 * nrows + 0.4
    fig = _new_figure(4.0 * ncols, height)
    for k, panel in enumerate(panels):
        label, positions = panel[0], panel[1]
        trajectory = panel[2] if len(panel) > 2 else None
        ax = fig.add_subplot(nrows, ncols, k + 1)
        uavs = grid_to_xy(np.asarray(positions).reshape(-1, 2), cfg)
        serving, _ = associate(users, uavs, cfg, np.random.default_rng(rng_seed))
        draw_deployment(ax, cfg, users, uavs, serving=serving, heatmap=heat,
                        trajectories=None if trajectory is None else _paths_xy(trajectory, cfg),
                        title=f"{label}: {int((serving >= 0).sum())} served")
        if k % ncols:
            ax.set_ylabel("")
        if k < n - ncols:
            ax.set_xlabel("")
    # the title just above the first row, whatever the number of rows
    fig.subplots_adjust(wspace=0.25, hspace=0.3, top=1.0 - 0.75 / height)
    if title:
        fig.suptitle(title, fontsize=11, y=1.0 - 0.2 / height)
    return save_png(fig, path)


def episode_gif(cfg: MUNConfig, episode: Episode, path: PathLike, title: Optional[str] = None,
                fps: float = 3.0, rng_seed: int = 0) -> Path:
    """One episode as an animated GIF: a frame per step with the users coloured by their
    serving UAV, the coverage circles and the paths so far (written atomically).

    :param cfg: the scenario
    :param episode: a :class:`sb3_mun.evaluation.rollout.Episode`
    :param path: destination ``.gif``
    :param title: title above each frame's step counter
    :param fps: frames per second (> 0)
    :param rng_seed: RB seed under ``rb_model="random"``
    """
    from matplotlib.animation import PillowWriter

    if not fps > 0:
        raise ValueError(f"fps={fps!r}: must be > 0")
    users = np.asarray(episode.users_xy, dtype=np.float64)
    heat = _heatmap(users, cfg)
    traj = _paths_xy(episode.positions, cfg)
    fig = _new_figure(5.0, 5.2)
    ax = fig.add_subplot()

    def write(tmp: Path) -> None:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi=80):
            for t in range(len(traj)):
                ax.clear()
                uavs = grid_to_xy(episode.positions[t], cfg)
                serving, _ = associate(users, uavs, cfg, np.random.default_rng(rng_seed))
                step = f"step {t}/{len(traj) - 1}: {int((serving >= 0).sum())} served"
                draw_deployment(ax, cfg, users, uavs, serving=serving, heatmap=heat,
                                trajectories=traj[:t + 1],
                                title=f"{title}\n{step}" if title else step)
                writer.grab_frame()

    atomic_write_with(Path(path), write, suffix=".gif")
    return Path(path)


def mission_gif(cfg: MUNConfig, mission, episode, path: PathLike, title: Optional[str] = None,
                bound: Optional[np.ndarray] = None, fps: float = 4.0) -> Path:
    """One flight through a mission as an animated GIF: a frame per move with that move's users
    (coloured by their serving UAV) and heatmap, the fleet (each UAV keeps its colour; losses
    and arrivals change the fleet) and the served users (written atomically).

    :param cfg: the scenario
    :param mission: the :class:`sb3_mun.evaluation.missions.Mission`
    :param episode: its :class:`sb3_mun.evaluation.missions.DynamicEpisode`
    :param path: destination ``.gif``
    :param title: title above each frame's move counter
    :param bound: the upper bound per move, shown beside the served users
    :param fps: frames per second (> 0)
    """
    from matplotlib.animation import PillowWriter

    if not fps > 0:
        raise ValueError(f"fps={fps!r}: must be > 0")
    fig = _new_figure(5.0, 5.2)
    ax = fig.add_subplot()

    def write(tmp: Path) -> None:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi=64):
            for t, users in enumerate(mission.users_per_move):
                ax.clear()
                numbers = np.asarray(episode.uav_numbers[t])
                local = {int(n): k for k, n in enumerate(numbers)}
                serving = np.array([local.get(int(n), -1) for n in episode.serving[t]], dtype=np.int64)
                line = (f"move {t}/{mission.n_moves}: {len(numbers)} UAVs, {int(episode.served_total[t])} of "
                        f"{len(users)} served" + (f" (bound {int(bound[t])})" if bound is not None else ""))
                draw_deployment(ax, cfg, users, grid_to_xy(episode.positions[t], cfg), serving=serving,
                                heatmap=density_map_per_move(users, cfg), uav_colours=numbers,
                                title=f"{title}\n{line}" if title else line)
                writer.grab_frame()

    atomic_write_with(Path(path), write, suffix=".gif")
    return Path(path)


def trajectory_figure(cfg: MUNConfig, episode: Episode, path: PathLike,
                      title: Optional[str] = None) -> Path:
    """The UAV paths of one episode (left) and served users per step (right).

    :param cfg: the scenario
    :param episode: a :class:`sb3_mun.evaluation.rollout.Episode`
    :param path: destination ``.png``
    :param title: figure title
    """
    fig = _new_figure(9.0, 4.3)
    ax = fig.add_subplot(1, 2, 1)
    traj = grid_to_xy(episode.positions.reshape(-1, 2), cfg).reshape(episode.positions.shape)
    draw_deployment(ax, cfg, episode.users_xy, traj[-1], serving=episode.serving,
                    heatmap=_heatmap(episode.users_xy, cfg),
                    trajectories=_paths_xy(episode.positions, cfg),
                    title=f"paths over {len(traj) - 1} steps (o: start, ^: end)")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(np.arange(len(episode.served_total)), episode.served_total, "-o", markersize=3)
    ax2.set_xlabel("step")
    ax2.set_ylabel("served users")
    ax2.set_title(f"final {episode.final_served}, episode mean {episode.mean_served:.1f}",
                  fontsize=9)
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_png(fig, path)


def read_scalars(run_dir: PathLike, tags: Sequence[str]) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Scalars of the TensorBoard event files in ``run_dir`` (recursively), merged and
    sorted by step (a resumed run has several files).

    :param run_dir: the run folder
    :param tags: the tags to read
    :return: tag -> ``(steps, values)``; tags not found are left out
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    found: Dict[str, List[Tuple[int, float, float]]] = {}
    for f in sorted(Path(run_dir).rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        try:
            acc.Reload()
        except Exception:  # a truncated event file: use what other files hold
            continue
        have = set(acc.Tags().get("scalars", []))
        for tag in tags:
            if tag in have:
                found.setdefault(tag, []).extend((e.step, e.wall_time, e.value) for e in acc.Scalars(tag))
    out = {}
    for tag, events in found.items():
        events.sort(key=lambda e: (e[0], e[1]))
        out[tag] = (np.array([e[0] for e in events], dtype=np.int64),
                    np.array([e[2] for e in events], dtype=np.float64))
    return out


def epoch_means(values: np.ndarray, points_per_epoch: int) -> Tuple[np.ndarray, np.ndarray]:
    """Group consecutive points into epochs: means and standard deviations (the last epoch
    may be partial).

    :param values: one value per point
    :param points_per_epoch: points in one epoch (>= 1)
    """
    if points_per_epoch < 1:
        raise ValueError(f"points_per_epoch={points_per_epoch}: must be >= 1")
    n = len(values)
    groups = [values[i:i + points_per_epoch] for i in range(0, n, points_per_epoch)]
    return (np.array([g.mean() for g in groups]), np.array([g.std() for g in groups]))


def convergence_figure(run_dir: PathLike, path: PathLike, episodes_per_epoch: int = 150,
                       n_envs: Optional[int] = None, title: Optional[str] = None) -> Optional[Path]:
    """The training curve (the paper's Fig. 3) from a run's TensorBoard events.

    Left: ``connectivity/served_final`` grouped into epochs of ``episodes_per_epoch``
    episodes. Each logged point is the mean over the env copies that finished an episode at
    that step (all copies finish together), so an epoch is ``ceil(episodes_per_epoch /
    n_envs)`` consecutive points; the band is +- one standard deviation within the epoch, the
    dashed line the K-means baseline on the same training UDs (``connectivity/kmeans``).
    Faint dots: the logged points themselves (x in epochs). Right (if the run evaluated):
    ``eval/served_final`` on the held-out pool against timesteps, with ``eval/kmeans``.

    :param run_dir: the run folder (TensorBoard events, ``config.yaml`` for ``n_envs``)
    :param path: destination ``.png``
    :param episodes_per_epoch: episodes per epoch (150 in the paper)
    :param n_envs: env copies of the run (default: ``hyperparams.n_envs`` of its config.yaml, else 1)
    :param title: figure title (default: the run folder's name)
    :return: the path, or ``None`` when the run has no ``connectivity/served_final`` events
    """
    run_dir = Path(run_dir)
    if n_envs is None:
        n_envs = _run_n_envs(run_dir)
    data = read_scalars(run_dir, [TRAIN_TAG, KMEANS_TAG, EVAL_TAG, EVAL_KMEANS_TAG])
    if TRAIN_TAG not in data:
        return None
    per_epoch = max(1, -(-int(episodes_per_epoch) // max(1, int(n_envs))))
    has_eval = EVAL_TAG in data
    fig = _new_figure(10.0 if has_eval else 5.5, 4.0)
    ax = fig.add_subplot(1, 2 if has_eval else 1, 1)
    _, values = data[TRAIN_TAG]
    mean, std = epoch_means(values, per_epoch)
    epochs = np.arange(1, len(mean) + 1)
    ax.plot(np.arange(1, len(values) + 1) / per_epoch, values, ".", color="C0", alpha=0.2,
            markersize=2, label="each logged episode")
    ax.plot(epochs, mean, "-o", markersize=3, color="C0", label="MA-CDQL (epoch mean)")
    ax.fill_between(epochs, mean - std, mean + std, color="C0", alpha=0.2)
    if KMEANS_TAG in data:
        k_mean, _ = epoch_means(data[KMEANS_TAG][1], per_epoch)
        ax.plot(np.arange(1, len(k_mean) + 1), k_mean, "--o", markersize=3, color="C3",
                label="K-means (same UDs)")
    ax.set_xlabel(f"epoch ({episodes_per_epoch} episodes)")
    ax.set_ylabel("served users at the last step")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if has_eval:
        ax2 = fig.add_subplot(1, 2, 2)
        steps, ev = data[EVAL_TAG]
        ax2.plot(steps, ev, "-o", markersize=3, color="C0", label="MA-CDQL (held-out test UDs)")
        if EVAL_KMEANS_TAG in data:
            ks, kv = data[EVAL_KMEANS_TAG]
            ax2.plot(ks, kv, "--o", markersize=3, color="C3", label="K-means")
        ax2.set_xlabel("timesteps")
        ax2.set_ylabel("mean served users")
        ax2.grid(alpha=0.3)
        ax2.legend(fontsize=8)
    fig.suptitle(title if title is not None else run_dir.name, fontsize=10)
    return save_png(fig, path)


def _run_n_envs(run_dir: Path) -> int:
    import yaml

    try:
        content = yaml.safe_load((run_dir / "config.yaml").read_text())
        return max(1, int(content["hyperparams"]["n_envs"]))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return 1


def safe_name(text: str) -> str:
    """A file-name-safe version of a row or run name.

    :param text: any name
    """
    out = "".join(c if c.isalnum() or c in "-_." else "_" for c in text)
    return out.strip("_") or "model"


def evaluation_figures(run, models, out_dir: PathLike, ud_index: int = 0, n_jobs: int = 1) -> List[Path]:
    """The figures of an evaluation, into ``out_dir``:

    - ``deployment_<column>.png`` per column: UD ``ud_index``'s final placements of K-means,
      each model (with its UAVs' paths; and its K-means-start row), and the best known, four
      panels per row;
    - ``trajectory_<column>_<model>.png`` per column and model: that UD's episode (and
      ``trajectory_<column>_<model>_kmeans-start.png`` for its K-means-start row);
    - ``convergence_<model>.png`` per model whose run folder holds TensorBoard events.

    :param run: the :class:`sb3_mun.evaluation.loop.EvalRun` of :func:`sb3_mun.evaluation.loop.evaluate`
    :param models: the :class:`sb3_mun.evaluation.loading.LoadedModel` list evaluated
    :param out_dir: destination folder
    :param ud_index: the UD shown
    :param n_jobs: processes drawing the columns' figures (the same files)
    :return: the written paths
    """
    out = Path(out_dir)
    trained = [(m.name, m.cfg) for m in models]  # names and scenarios only: cheap to send to workers
    jobs = []
    for cell in run.cells:
        k = min(ud_index, len(cell.uds) - 1)
        episodes = {name: eps[k] for name, eps in run.episodes[cell.column].items()}
        base = {name: run.baselines[cell.column][name]["positions"][k] for name in ("K-means", "best known")}
        jobs.append((cell, k, base, episodes))
    if n_jobs > 1 and len(jobs) > 1:
        from joblib import Parallel, delayed

        parts = Parallel(n_jobs=min(n_jobs, len(jobs)))(
            delayed(_column_figures)(cell, k, base, episodes, trained, out) for cell, k, base, episodes in jobs)
    else:
        parts = [_column_figures(cell, k, base, episodes, trained, out) for cell, k, base, episodes in jobs]
    written = [p for part in parts for p in part]
    for m in models:
        p = convergence_figure(m.run_dir, out / f"convergence_{safe_name(m.name)}.png", title=m.name)
        if p is not None:
            written.append(p)
    return written


def _column_figures(cell, k: int, base: Dict[str, np.ndarray], episodes: Dict[str, Episode],
                    trained: Sequence[Tuple[str, MUNConfig]], out: Path) -> List[Path]:
    """One column's deployment and trajectory figures (:func:`evaluation_figures`)."""
    from sb3_mun.evaluation.cells import model_cell_cfg

    users = cell.uds[k]
    panels = [("K-means", base["K-means"])]
    for name, ep in episodes.items():
        panels.append((name, ep.positions[-1], ep.positions))
    panels.append(("best known", base["best known"]))
    # heatmap drawn with the first model's parameters (the env's), else the cell's
    cfg = model_cell_cfg(trained[0][1], cell.cfg) if trained else cell.cfg
    written = [deployment_figure(cfg, users, panels, out / f"deployment_{cell.column}.png",
                                 title=f"{cell.column} ({cell.setting}, {cell.pool} pool, UD {k}, "
                                       f"{cell.cfg.n_uavs} UAVs)")]
    for name_m, cfg_m in trained:
        for name, suffix in ((name_m, ""), (f"K-means + {name_m}", "_kmeans-start")):
            if name in episodes:
                written.append(trajectory_figure(
                    model_cell_cfg(cfg_m, cell.cfg), episodes[name],
                    out / f"trajectory_{cell.column}_{safe_name(name_m)}{suffix}.png",
                    title=f"{name} on {cell.column}, UD {k}"))
    return written


def evaluation_gif(run, models, out_dir: PathLike, ud_index: int = 0) -> Path:
    """``episode_<column>_<model>.gif`` in ``out_dir``: the first model's episode on UD
    ``ud_index`` of the first column (:func:`episode_gif`).

    :param run: the :class:`sb3_mun.evaluation.loop.EvalRun` of :func:`sb3_mun.evaluation.loop.evaluate`
    :param models: the :class:`sb3_mun.evaluation.loading.LoadedModel` list evaluated
    :param out_dir: destination folder
    :param ud_index: the UD shown
    """
    from sb3_mun.evaluation.cells import model_cell_cfg

    if not models or not run.cells:
        raise ValueError("an evaluation GIF needs at least one model and one column")
    cell, m = run.cells[0], models[0]
    k = min(ud_index, len(cell.uds) - 1)
    episode = run.episodes[cell.column][m.name][k]
    return episode_gif(model_cell_cfg(m.cfg, cell.cfg), episode,
                       Path(out_dir) / f"episode_{cell.column}_{safe_name(m.name)}.gif",
                       title=f"{m.name} on {cell.column}, UD {k}")

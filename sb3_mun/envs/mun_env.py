"""The multi-UAV network as a PettingZoo ``ParallelEnv``.

Each UAV ``uav_i`` moves one cell per step on the ``M x M`` intersections; all UAVs act at
once. After every move the numerical model (:class:`sb3_mun.core.model.MUNModel`) associates
the users and rewards each UAV with the paper's four-part reward; the env only keeps the
episode (UD, positions, time) and speaks PettingZoo's API.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, NoReturn, Optional, Sequence, Tuple

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from sb3_mun.config import MUNConfig
from sb3_mun.core.association import RANDOM
from sb3_mun.core.geometry import apply_moves, check_grid_positions, random_start_positions
from sb3_mun.core.model import MUNModel
from sb3_mun.core.observation import observation_shape
from sb3_mun.uds import sample_ud, validate_users


def observation_space(cfg: MUNConfig) -> gymnasium.spaces.Box:
    """Each UAV's observation space.

    ``"grid"``: ``Box(0, high, (3, M, M))`` with ``high`` 1 on channels 0-1 and ``n_uavs`` on
    channel 2. ``"local"``: ``Box(0, high, (6, W, W))`` with ``high`` infinite on the loads and UAV
    counts (channels 0, 1, 3, 4: unbounded) and 1 on the area shares (2, 5); it is the same
    space on every grid and for every fleet, so one model flies them all.

    :param cfg: the scenario
    """
    shape = observation_shape(cfg)
    high = np.ones(shape, dtype=np.float32)
    if cfg.observation == "local":
        high[[0, 1, 3, 4]] = np.inf
    else:
        high[2] = cfg.n_uavs
    return gymnasium.spaces.Box(0.0, high, dtype=np.float32)


def action_array(actions: Dict[str, int], agents: Sequence[str]) -> np.ndarray:
    """The actions of ``agents`` as an int64 array: every agent's, integers, and none for an
    agent not in ``agents`` (a ``ValueError`` naming the agent and the value otherwise). The
    range 0..4 is :func:`~sb3_mun.core.geometry.apply_moves`'s check (:func:`raise_bad_actions`).

    :param actions: ``{agent: action}``
    :param agents: the live agents, in order
    """
    try:
        values = [actions[a] for a in agents]
    except KeyError as exc:
        raise ValueError(f"actions has no action for {exc.args[0]!r}") from None
    except TypeError:
        raise ValueError(f"actions={actions!r}: expected a dict {{agent: action}}") from None
    if len(actions) != len(values):
        unknown = [a for a in actions if a not in agents]
        raise ValueError(f"actions for {unknown}: not agents of this env (its agents: {list(agents)})")
    for v in values:  # Python ints (not bools: type(True) is bool) or NumPy integers
        if type(v) is not int and not isinstance(v, np.integer):
            bad = {a: v for a, v in zip(agents, values) if type(v) is not int and not isinstance(v, np.integer)}
            raise ValueError(f"actions {bad}: expected integers in 0..4")
    try:
        return np.fromiter(values, np.int64, len(values))
    except OverflowError:  # beyond int64: out of 0..4 all the same
        pass
    raise_bad_actions(actions, agents)


def raise_bad_actions(actions: Dict[str, int], agents: Sequence[str]) -> NoReturn:
    """The ``ValueError`` of actions out of 0..4, naming the agents and their values."""
    bad = {a: actions[a] for a in agents if not 0 <= actions[a] < 5}
    raise ValueError(f"actions {bad}: expected 0..4")


class MUNParallelEnv(ParallelEnv):
    """Multi-UAV network user-connectivity environment (PettingZoo parallel API).

    Observation of each UAV (:func:`observation_space`): ``Box(0, high, (3, M, M), float32)``,
    channel-first, index ``[x, y]``: [0] the UD map (see
    :func:`sb3_mun.core.observation.observation_map`), [1] one-hot of this UAV's position, [2]
    number of UAVs at each intersection; with ``cfg.observation="local"`` a ``(6, W, W)``
    window centred on the UAV instead (:mod:`sb3_mun.core.observation`). Action: ``Discrete(5)``,
    0 +y, 1 -y, 2 -x, 3 +x, 4 hover; a move off the area leaves the UAV in place.
    Episodes truncate after ``cfg.episode_steps`` steps (never terminate).

    :param cfg: the scenario (default: setting 1 of the paper)
    :param render_mode: ``None``, ``"rgb_array"`` or ``"human"``
    :param ud_pool: optional ``(n, U, 2)`` UDs (m) to draw from at reset; without it a UD is
        generated from ``cfg.ud_family``
    :param episodes_per_ud: consecutive episodes on one UD before a new one is drawn (the
        paper trains 150 episodes per UD; 1 draws a new UD every episode)
    :param ud_sampler: optional ``rng -> (U, 2)`` UD generator used at reset instead of the
        pool and of ``cfg.ud_family`` (e.g. the broad stream,
        :func:`sb3_mun.uds.stream.sample_stream_ud`); ``U`` may vary between UDs
    :param model: the numerical model (default ``MUNModel(cfg)``; pass one with another
        channel, association or reward component to train on it)
    """

    metadata = {"name": "mun_v0", "render_modes": ["human", "rgb_array"], "is_parallelizable": True,
                "render_fps": 4}

    def __init__(self, cfg: Optional[MUNConfig] = None, render_mode: Optional[str] = None,
                 ud_pool: Optional[Sequence[np.ndarray] | np.ndarray] = None,
                 episodes_per_ud: int = 1,
                 ud_sampler: Optional[Callable[[np.random.Generator], np.ndarray]] = None,
                 model: Optional[MUNModel] = None) -> None:
        self.cfg = cfg if cfg is not None else MUNConfig()
        if not isinstance(self.cfg, MUNConfig):
            raise ValueError(f"cfg must be a MUNConfig, got {type(self.cfg).__name__}")
        if model is not None and (not isinstance(model, MUNModel) or model.cfg != self.cfg):
            raise ValueError("model must be a MUNModel of this env's cfg")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: expected None or one of "
                             f"{self.metadata['render_modes']}")
        if not (isinstance(episodes_per_ud, int) and episodes_per_ud >= 1):
            raise ValueError(f"episodes_per_ud={episodes_per_ud!r}: must be an int >= 1")
        if ud_sampler is not None and (ud_pool is not None or not callable(ud_sampler)):
            raise ValueError("ud_sampler must be a callable rng -> (U, 2) users, and not be "
                             "combined with ud_pool")
        self.render_mode = render_mode
        self.episodes_per_ud = episodes_per_ud
        self.ud_sampler = ud_sampler
        self.ud_pool = None if ud_pool is None else np.stack([validate_users(u, self.cfg) for u in ud_pool])
        self.possible_agents = [f"uav_{i}" for i in range(self.cfg.n_uavs)]
        self.agents: list = []
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self._observation_space = observation_space(self.cfg)
        self._observation_spaces = {a: self._observation_space for a in self.possible_agents}
        self._action_spaces = {a: gymnasium.spaces.Discrete(5) for a in self.possible_agents}
        self.model = model if model is not None else MUNModel(self.cfg)
        self._step_model = self.model.evaluate_prepared  # bound once: the hot path of step()
        self._draws_rb_seed = self.model.rb_mode == RANDOM
        self._pool_maps: Dict[int, Tuple[np.ndarray, np.ndarray]] = {}
        self._ud_index: Optional[int] = None
        self._episodes_on_ud = 0
        self._stream_ud: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None
        self.np_random, self.np_random_seed = seeding.np_random(None)
        self._users = np.zeros((0, 2))
        self._pos = np.zeros((self.cfg.n_uavs, 2), dtype=np.int64)
        self._t = 0
        self._fig = None

    # ---------------------------------------------------------------- spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Discrete:
        return self._action_spaces[agent]

    # ---------------------------------------------------------------- accessors
    @property
    def users_xy(self) -> np.ndarray:
        """Users of the current episode ``(U, 2)`` (m)."""
        return self._users

    @property
    def uav_positions(self) -> np.ndarray:
        """Current UAV positions ``(I, 2)`` as grid indices ``[x, y]``."""
        return self._pos.copy()

    @property
    def serving(self) -> np.ndarray:
        """Serving UAV of each user at the current positions ``(U,)`` (-1: unserved)."""
        return self._serving.copy()

    @property
    def density(self) -> np.ndarray:
        """The ``(M, M)`` density behind the reward (H2, or user counts in non-HM mode)."""
        return self._density

    @property
    def ud_index(self) -> Optional[int]:
        """Index in ``ud_pool`` of the current UD (``None`` if not from the pool)."""
        return self._ud_index

    # ---------------------------------------------------------------- API
    def score_placement(self, positions: np.ndarray) -> Tuple[np.ndarray, int]:
        """Each UAV's reward and the served users if the UAVs stood at ``positions`` now.

        Scores a placement of the current UD without moving the UAVs or advancing the
        episode (with ``rb_model="random"`` it draws one RB seed from the env's generator).

        :param positions: ``(I, 2)`` int grid indices
        :return: ``(rewards (I,), served_total)`` in paper reward units
        """
        if not hasattr(self, "_users_c"):
            raise RuntimeError("score_placement() before reset()")
        names = ("_pos", "_serving", "_rbs", "_served", "_served_total", "_covered_density",
                 "_penalty", "_rewards", "_obs")
        saved = {n: getattr(self, n) for n in names if hasattr(self, n)}
        self._pos = self._check_positions(positions)
        try:
            self._evaluate()
            return self._rewards.copy(), int(self._served_total)
        finally:
            for n, v in saved.items():
                setattr(self, n, v)

    def reset(self, seed: Optional[int] = None,
              options: Optional[Dict[str, Any]] = None) -> Tuple[Dict[str, np.ndarray], Dict[str, dict]]:
        """Start an episode.

        :param seed: reseeds the env's generator
        :param options: ``{"users": (U, 2) array (m), "uav_positions": (I, 2) int grid indices}``,
            each optional; otherwise a UD from the pool / generator and random start
            intersections. Unknown keys are ignored with a warning (PettingZoo's API test
            passes arbitrary options).
        """
        if seed is not None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
            self._episodes_on_ud = 0
            self._ud_index = None
            self._stream_ud = None
        options = dict(options or {})
        unknown = sorted(set(options) - {"users", "uav_positions"})
        if unknown:  # PettingZoo's API test passes arbitrary options: warn, do not fail
            gymnasium.logger.warn(f"reset options: ignoring unknown key(s) {unknown}; "
                                  "known: ['uav_positions', 'users']")
        cfg = self.cfg
        if options.get("users") is not None:
            self._users = validate_users(options["users"], cfg)
            self._ud_index = None
            self._obs_map_f32, self._density = self.model.maps(self._users)
        elif self.ud_sampler is not None:
            if self._stream_ud is None or self._episodes_on_ud >= self.episodes_per_ud:
                users = validate_users(self.ud_sampler(self.np_random), cfg)
                self._stream_ud = (users, *self.model.maps(users))
                self._episodes_on_ud = 0
            self._users, self._obs_map_f32, self._density = self._stream_ud
            self._ud_index = None
        elif self.ud_pool is not None:
            if self._ud_index is None or self._episodes_on_ud >= self.episodes_per_ud:
                self._ud_index = int(self.np_random.integers(len(self.ud_pool)))
                self._episodes_on_ud = 0
            self._users = self.ud_pool[self._ud_index]
            if self._ud_index not in self._pool_maps:
                self._pool_maps[self._ud_index] = self.model.maps(self._users)
            self._obs_map_f32, self._density = self._pool_maps[self._ud_index]
        else:
            self._users = sample_ud(cfg, self.np_random)
            self._ud_index = None
            self._obs_map_f32, self._density = self.model.maps(self._users)
        self._episodes_on_ud += 1
        if options.get("uav_positions") is not None:
            self._pos = self._check_positions(options["uav_positions"])
        else:
            self._pos = random_start_positions(self.np_random, cfg.n_uavs, cfg.grid_m)
        self._users_c = np.ascontiguousarray(self._users, dtype=np.float64)
        self.agents = list(self.possible_agents)
        self._t = 0
        self._evaluate()
        observations = self._observations()
        infos = self._infos()
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def step(self, actions: Dict[str, int]):
        """Move every UAV, associate users and reward each UAV.

        :param actions: ``{agent: action}`` for every live agent, an integer (Python or NumPy)
            in 0..4; another agent, another type or value is a ``ValueError`` naming it
        """
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        act = action_array(actions, self.possible_agents)
        new = apply_moves(self._pos, act, self.cfg.grid_m)
        if new.shape[0] == 0:
            raise_bad_actions(actions, self.possible_agents)
        self._pos = new  # C4: a move off the area is void
        self._t += 1
        self._evaluate()
        observations = self._observations()
        infos = self._infos()
        rewards = {a: float(self._rewards[i]) for a, i in self.agent_name_mapping.items()}
        done = self._t >= self.cfg.episode_steps
        terminations = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        if done:
            # SuperSuit's vec env resets at once and merges the reset's infos over these, so
            # the last step's values also travel under a key no reset info has
            final = {"served_total": int(self._served_total), "ud_index": self._ud_index}
            for a, i in self.agent_name_mapping.items():
                infos[a]["final"] = {**final, "served": int(self._served[i])}
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    # ---------------------------------------------------------------- internals
    def _check_positions(self, positions: np.ndarray) -> np.ndarray:
        return check_grid_positions(positions, self.cfg.n_uavs, self.cfg.grid_m)

    def _evaluate(self) -> None:
        """Associate users at the current positions; reward parts and observations."""
        (self._serving, self._rbs, self._served, self._served_total, self._covered_density,
         self._penalty, self._rewards, self._obs) = self._step_model(
            self._users_c, self._pos, self.model.rb_seed(self.np_random) if self._draws_rb_seed else 0,
            self._density, self._obs_map_f32)

    def _observations(self) -> Dict[str, np.ndarray]:
        obs = self._obs
        return {a: obs[i] for a, i in self.agent_name_mapping.items()}

    def _infos(self) -> Dict[str, dict]:
        total = self._served_total
        return {a: {"served": int(self._served[i]), "served_total": int(total),
                    "covered_density": self._covered_density, "penalty": float(self._penalty[i]),
                    "step": self._t, "ud_index": self._ud_index}
                for a, i in self.agent_name_mapping.items()}

    # ---------------------------------------------------------------- rendering
    def render(self) -> Optional[np.ndarray]:
        """Draw users, heatmap, UAVs and coverage circles (``"rgb_array"`` returns the image)."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode at construction")
            return None
        import matplotlib

        from sb3_mun.envs.rendering import draw_deployment, figure_to_rgb

        if self.render_mode == "rgb_array":
            from matplotlib.figure import Figure

            fig = Figure(figsize=(5, 5), dpi=80)
            ax = fig.add_subplot()
            self._draw(ax, draw_deployment)
            return figure_to_rgb(fig)
        import matplotlib.pyplot as plt

        if self._fig is None:
            if matplotlib.get_backend().lower() == "agg":
                gymnasium.logger.warn("render_mode='human' with the non-interactive Agg backend: "
                                      "nothing will be shown")
            plt.ion()
            self._fig = plt.figure(figsize=(5, 5))
        self._fig.clf()
        self._draw(self._fig.add_subplot(), draw_deployment)
        self._fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def _draw(self, ax, draw_deployment) -> None:
        draw_deployment(ax, self.cfg, self._users, self._pos * self.cfg.cell_m, self._serving,
                        heatmap=self._density,
                        title=f"t={self._t}  served={self._served_total}/{len(self._users)}")

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

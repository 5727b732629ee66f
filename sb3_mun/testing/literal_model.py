"""The literal, per-user, pure-Python MUN model: an independent oracle for tests and benchmarks.

Everything here follows the model as ``docs/model.md`` states it, one user / UAV / pixel at a
time with the ``math`` module and Python lists, no numpy in any hot loop. It exists to
(1) check the vectorised / compiled package against an independent implementation and
(2) give the "literal per-user pure-Python implementation" the speed targets are measured
against (``bench/bench_env.py``, ``bench/bench_heatmap.py``).

Contents

* :func:`literal_path_loss_db` -- one link's path loss under each ``channel`` (the paper's,
  Al-Hourani's, TR 36.777's, expected or sampled, with shadowing), the random draws from the
  same splitmix64 hash of the seed and the link's millimetre positions as the package's kernel.
* :func:`literal_associate` -- coverage, path loss, SINR, RBs needed and the two-stage
  association, both ``rb_model="full_load"`` and ``"random"``. The random mode consumes the
  same Mersenne-Twister stream as the package's numba kernel (``np.random.seed(rb_seed)``
  there; here Python's ``random.Random`` put into the identical ``init_genrand`` state), so
  given the same ``rb_seed`` both draw identical RB orders.
* :func:`literal_heatmap` -- Algorithm 1: ``H0`` by looping every pixel and every user, then
  ``iterations`` Jacobi passes of the clipped box mean by explicit loops.
* :func:`literal_downsample` / :func:`literal_density_map` / :func:`literal_user_counts` -- the
  package's documented pooling onto the ``M x M`` intersections, written as loops.
* :class:`LiteralMUN` -- the environment: ``reset(users, positions, density_map)`` and
  ``step(actions)`` do what ``sb3_mun.envs.MUNParallelEnv.step`` does (moves with C4,
  association, the four-part reward, 3-channel ``M x M`` observations as nested lists).

Importable like ``pettingzoo.test``: ``from sb3_mun.testing.literal_model import LiteralMUN``.
The ``bench/`` scripts check the package against it before timing, ``tests/test_physics.py``
checks the association against it; it imports neither numpy nor the package.
"""

from __future__ import annotations

import math
import random
from typing import Dict, List, Sequence, Tuple

RB_INFEASIBLE = 2**30

#: grid moves of the five actions: 0 +y, 1 -y, 2 -x, 3 +x, 4 hover
MOVES = ((0, 1), (0, -1), (-1, 0), (1, 0), (0, 0))


# ---------------------------------------------------------------------------- RNG
def _mt_init_genrand(seed: int) -> List[int]:
    """MT19937 ``init_genrand`` state (what numba's / numpy-legacy ``seed(int)`` builds)."""
    mt = [0] * 624
    s = seed & 0xFFFFFFFF
    for i in range(624):
        mt[i] = s
        s = (1812433253 * (s ^ (s >> 30)) + i + 1) & 0xFFFFFFFF
    return mt


def mt_random(seed: int) -> random.Random:
    """A ``random.Random`` whose ``random()`` stream equals numba's after ``np.random.seed(seed)``.

    Both produce 53-bit doubles as ``(a >> 5, b >> 6)`` from MT19937 (``genrand_res53``).
    """
    r = random.Random()
    r.setstate((3, tuple(_mt_init_genrand(seed) + [624]), None))
    return r


# ---------------------------------------------------------------------------- channels
_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15

#: Al-Hourani, Kandeepan and Lardner 2014: (a, b, eta_LoS dB, eta_NLoS dB)
AL_HOURANI = {"suburban": (4.88, 0.43, 0.1, 21.0), "urban": (9.61, 0.16, 1.0, 20.0),
              "dense_urban": (12.08, 0.11, 1.6, 23.0), "high_rise": (27.23, 0.08, 2.3, 34.0)}


def _splitmix(z: int) -> int:
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def literal_link_key(seed: int, user, uav) -> int:
    """The link's hash: the seed, then the user's and the UAV's x and y rounded to the mm."""
    h = _splitmix((seed + _GOLDEN) & _MASK64)
    for coord in (user[0], user[1], uav[0], uav[1]):
        mm = math.floor(coord * 1000.0 + 0.5) & _MASK64
        h = _splitmix(((h ^ mm) + _GOLDEN) & _MASK64)
    return h


def literal_uniform(key: int, stream: int) -> float:
    return (_splitmix((key + stream * _GOLDEN) & _MASK64) >> 11) / 2.0**53


def literal_normal(key: int) -> float:
    u1 = 1.0 - literal_uniform(key, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * literal_uniform(key, 2))


def literal_p_los(cfg, horizontal: float) -> float:
    """LoS probability of a link at a horizontal distance (Al-Hourani's, or TR 36.777 B-1)."""
    h = cfg.altitude_m
    if cfg.channel == "al_hourani":
        a, b = AL_HOURANI[cfg.channel_env][:2]
        theta = math.degrees(math.atan2(h, horizontal))
        return 1.0 / (1.0 + a * math.exp(-b * (theta - a)))
    if cfg.channel == "3gpp_uma_av":
        if h > 100.0:
            return 1.0
        d1, p1 = max(460 * math.log10(h) - 700, 18), 4300 * math.log10(h) - 3800
    elif cfg.channel == "3gpp_umi_av":
        d1, p1 = max(294.05 * math.log10(h) - 432.94, 18), 233.98 * math.log10(h) - 0.95
    elif cfg.channel == "3gpp_rma_av":
        if h > 40.0:
            return 1.0
        d1, p1 = max(1350.8 * math.log10(h) - 1602, 18), max(15021 * math.log10(h) - 16053, 1000)
    else:
        return 1.0
    if horizontal <= d1:
        return 1.0
    return d1 / horizontal + math.exp(-horizontal / p1) * (1 - d1 / horizontal)


def literal_3gpp_loss_db(cfg, los: bool, d3: float) -> float:
    """TR 36.777 Table B-2 (aerial rows), h_UT the UAV altitude, f_c in GHz."""
    h, fc = cfg.altitude_m, cfg.carrier_mhz / 1000.0
    if cfg.channel == "3gpp_uma_av":
        if los:
            return 28.0 + 22 * math.log10(d3) + 20 * math.log10(fc)
        return -17.5 + (46 - 7 * math.log10(h)) * math.log10(d3) + 20 * math.log10(40 * math.pi * fc / 3)
    if cfg.channel == "3gpp_umi_av":
        fspl = 20 * math.log10(40 * math.pi * d3 * fc / 3)
        pl_los = max(fspl, 30.9 + (22.25 - 0.5 * math.log10(h)) * math.log10(d3) + 20 * math.log10(fc))
        if los:
            return pl_los
        return max(pl_los, 32.4 + (43.2 - 7.6 * math.log10(h)) * math.log10(d3) + 20 * math.log10(fc))
    pl_los = max(23.9 - 1.8 * math.log10(h), 20) * math.log10(d3) + 20 * math.log10(40 * math.pi * fc / 3)
    if los:
        return pl_los
    return max(pl_los, -12 + (35 - 5.3 * math.log10(h)) * math.log10(d3) + 20 * math.log10(40 * math.pi * fc / 3))


def literal_3gpp_sigma_db(cfg, los: bool) -> float:
    h = cfg.altitude_m
    if cfg.channel == "3gpp_uma_av":
        return 4.64 * math.exp(-0.0066 * h) if los else 6.0
    if cfg.channel == "3gpp_umi_av":
        return max(5 * math.exp(-0.01 * h), 2.0) if los else 8.0
    return 4.2 * math.exp(-0.0046 * h) if los else 6.0


def literal_path_loss_db(cfg, user, uav) -> float:
    """Path loss of the link ``user`` (x, y) - ``uav`` (x, y) under ``cfg``'s channel (dB)."""
    horizontal = math.hypot(user[0] - uav[0], user[1] - uav[1])
    d3 = math.sqrt(horizontal * horizontal + cfg.altitude_m ** 2)
    fspl = 20.0 * math.log10(d3) + 20.0 * math.log10(cfg.carrier_mhz) - 27.55
    channel = getattr(cfg, "channel", "paper")
    sampled = getattr(cfg, "channel_form", "expected") == "sampled"
    sigma = getattr(cfg, "shadowing_db", 0.0)
    key = literal_link_key(getattr(cfg, "channel_seed", 0), user, uav) if (sampled or sigma > 0) else 0
    if channel == "paper":
        loss = fspl + cfg.eta_db
    elif channel == "al_hourani":
        p = literal_p_los(cfg, horizontal)
        eta_los, eta_nlos = AL_HOURANI[cfg.channel_env][2:]
        if sampled:
            loss = fspl + (eta_los if literal_uniform(key, 0) < p else eta_nlos)
        else:
            loss = fspl + eta_los * p + eta_nlos * (1 - p)
    else:
        p = literal_p_los(cfg, horizontal)
        if sampled:
            los = literal_uniform(key, 0) < p
            loss = literal_3gpp_loss_db(cfg, los, d3)
            sigma = literal_3gpp_sigma_db(cfg, los)
        else:
            loss = p * literal_3gpp_loss_db(cfg, True, d3) + (1 - p) * literal_3gpp_loss_db(cfg, False, d3)
    if sigma > 0:
        loss += sigma * literal_normal(key)
    return loss


# ---------------------------------------------------------------------------- physics
def literal_link(users: Sequence[Sequence[float]], uavs: Sequence[Sequence[float]], cfg):
    """Per user and UAV: coverage, gain, full-load SINR and RBs needed, as nested lists.

    1. covered iff horizontal distance <= r (inclusive);
    2. PL = 20 log10(d) + 20 log10(f_MHz) - 27.55 + eta, d the 3-D distance, under the paper's
       channel, else :func:`literal_path_loss_db`; G = 10^(-PL/10);
    3. SINR = P G_iu / (n0 + sum_{j != i, j covers u} P G_ju);
    4. N_iu = ceil(r_min / (W_RB log2(1 + SINR))).
    """
    r = cfg.altitude_m * math.tan(math.radians(cfg.aperture_deg) / 2.0)
    h = cfg.altitude_m
    p = 10.0 ** (cfg.tx_psd_dbm_hz / 10.0)
    n0 = 10.0 ** (cfg.noise_psd_dbm_hz / 10.0)
    n_uavs = len(uavs)
    paper = getattr(cfg, "channel", "paper") == "paper" and getattr(cfg, "shadowing_db", 0.0) == 0
    covers, gain, sinr, need = [], [], [], []
    for (xu, yu) in users:
        cov_u, g_u = [], []
        for (xi, yi) in uavs:
            dh = math.hypot(xu - xi, yu - yi)
            cov_u.append(dh <= r)
            if paper:
                d3 = math.sqrt(dh * dh + h * h)
                pl = 20.0 * math.log10(d3) + 20.0 * math.log10(cfg.carrier_mhz) - 27.55 + cfg.eta_db
            else:
                pl = literal_path_loss_db(cfg, (xu, yu), (xi, yi))
            g_u.append(10.0 ** (-pl / 10.0))
        s_u, n_u = [], []
        for i in range(n_uavs):
            if not cov_u[i]:
                s_u.append(0.0)
                n_u.append(RB_INFEASIBLE)
                continue
            # an exact sum: users at mirror-image positions get identical SINRs, so their
            # ties are broken by index (as in the compiled kernel), not by rounding
            interference = math.fsum(p * g_u[j] for j in range(n_uavs) if j != i and cov_u[j])
            s = p * g_u[i] / (n0 + interference)
            s_u.append(s)
            if s <= 0.0:
                n_u.append(RB_INFEASIBLE)
            else:
                n_u.append(min(math.ceil(cfg.r_min_bps / (cfg.rb_bandwidth_hz * math.log2(1.0 + s))),
                               RB_INFEASIBLE))
        covers.append(cov_u)
        gain.append(g_u)
        sinr.append(s_u)
        need.append(n_u)
    return covers, gain, sinr, need


def literal_associate(users, uavs, cfg, rb_seed: int = 0) -> Tuple[List[int], List[int]]:
    """The paper's two-stage association, literally; returns ``(serving, rbs)`` lists.

    Each user ranks its covering UAVs by SINR, descending (ties: lower UAV index). Round
    ``k``: every unserved user with a ``k``-th ranked UAV requests it; requests are handled in
    descending SINR (ties: lower user index). ``full_load``: admit iff ``N_iu`` <= remaining
    RBs. ``random``: the UAV's free RBs in random order (fresh draw of ``n_rb`` keys per
    request, as the package does), each RB's rate counting only the other covering UAVs
    already using that RB, until the rate reaches ``r_min`` (admit, mark the RBs) or the free
    RBs run out (reject, nothing marked).

    :param rb_seed: seed of the random RB order (``rb_model="random"`` only)
    """
    n_users, n_uavs = len(users), len(uavs)
    covers, gain, sinr, need = literal_link(users, uavs, cfg)
    p = 10.0 ** (cfg.tx_psd_dbm_hz / 10.0)
    n0 = 10.0 ** (cfg.noise_psd_dbm_hz / 10.0)
    n_rb = cfg.n_rb
    random_mode = cfg.rb_model == "random"
    rnd = mt_random(rb_seed) if random_mode else None
    # ranking: covering UAVs by descending SINR, ties lower index (stable sort on -SINR)
    ranking = []
    for u in range(n_users):
        cov = [i for i in range(n_uavs) if covers[u][i]]
        ranking.append(sorted(cov, key=lambda i: -sinr[u][i]))
    serving = [-1] * n_users
    rbs = [0] * n_users
    remaining = [n_rb] * n_uavs
    used = [[False] * n_rb for _ in range(n_uavs)]
    k = 0
    while True:
        requests = [u for u in range(n_users) if serving[u] < 0 and len(ranking[u]) > k]
        if not requests:
            break
        # descending SINR towards the requested UAV, ties lower user index (stable sort)
        requests.sort(key=lambda u: -sinr[u][ranking[u][k]])
        for u in requests:
            i = ranking[u][k]
            if not random_mode:
                if need[u][i] <= remaining[i]:
                    serving[u] = i
                    rbs[u] = need[u][i]
                    remaining[i] -= need[u][i]
                continue
            keys = [rnd.random() for _ in range(n_rb)]
            free = [b for b in range(n_rb) if not used[i][b]]
            free.sort(key=lambda b: keys[b])
            signal = p * gain[u][i]
            rate = 0.0
            taken = []
            for b in free:
                interference = 0.0
                for j in range(n_uavs):
                    if j != i and covers[u][j] and used[j][b]:
                        interference += p * gain[u][j]
                rate += cfg.rb_bandwidth_hz * math.log2(1.0 + signal / (n0 + interference))
                taken.append(b)
                if rate >= cfg.r_min_bps:
                    break
            if rate >= cfg.r_min_bps:
                for b in taken:
                    used[i][b] = True
                serving[u] = i
                rbs[u] = len(taken)
                remaining[i] -= len(taken)
        k += 1
    return serving, rbs


# ---------------------------------------------------------------------------- heatmap
def literal_heatmap(users, side_m: float, n: int, coh_r_m: float, broad_r: int,
                iterations: int) -> List[List[float]]:
    """Algorithm 1 with literal loops; ``[i][j]`` is the pixel at ``(i, j) * side_m / (n - 1)``."""
    h = [[0.0] * n for _ in range(n)]
    for i in range(n):
        x = i * side_m / (n - 1)
        for j in range(n):
            y = j * side_m / (n - 1)
            count = 0
            for (xu, yu) in users:
                if math.hypot(x - xu, y - yu) <= coh_r_m:
                    count += 1
            h[i][j] = float(count)
    for _ in range(iterations):
        prev = h
        h = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(n):
                total = 0.0
                cnt = 0
                for a in range(max(i - broad_r, 0), min(i + broad_r, n - 1) + 1):
                    for b in range(max(j - broad_r, 0), min(j + broad_r, n - 1) + 1):
                        total += prev[a][b]
                        cnt += 1
                h[i][j] = total / cnt
    return h


def literal_downsample(h: List[List[float]], grid_cells: int) -> List[List[float]]:
    """Mean of each intersection's (clipped) Voronoi cell of pixels; half-way pixels split."""
    n = len(h)
    s = (n - 1) // grid_cells
    m = grid_cells + 1
    weights = []
    for k in range(m):
        row = []
        for p in range(n):
            d2 = 2 * abs(p - k * s)
            row.append(1.0 if d2 < s else (0.5 if d2 == s else 0.0))
        tot = sum(row)
        weights.append([w / tot for w in row])
    out = [[0.0] * m for _ in range(m)]
    for kx in range(m):
        for ky in range(m):
            acc = 0.0
            for px in range(n):
                wx = weights[kx][px]
                if wx == 0.0:
                    continue
                for py in range(n):
                    wy = weights[ky][py]
                    if wy != 0.0:
                        acc += wx * wy * h[px][py]
            out[kx][ky] = acc
    return out


def literal_density_map(users, cfg) -> List[List[float]]:
    """``H2``: Algorithm 1, downsampled, scaled to sum to the number of users."""
    h = literal_heatmap(users, cfg.side_m, cfg.heatmap_n, cfg.coh_r_m, cfg.broad_r, cfg.heatmap_iters)
    h2 = literal_downsample(h, cfg.grid_cells)
    total = sum(sum(row) for row in h2)
    if total > 0:
        h2 = [[v * len(users) / total for v in row] for row in h2]
    return h2


def literal_user_counts(users, cfg) -> List[List[float]]:
    """Users per intersection (nearest intersection, round-half-even like ``np.rint``)."""
    m = cfg.grid_m
    out = [[0.0] * m for _ in range(m)]
    for (x, y) in users:
        out[round(x / cfg.cell_m)][round(y / cfg.cell_m)] += 1.0
    return out


# ---------------------------------------------------------------------------- environment
class LiteralMUN:
    """Pure-Python counterpart of ``MUNParallelEnv`` (one UD per :meth:`reset`).

    :param cfg: the scenario (``MUNConfig``)
    :param rb_seed_rng: for ``rb_model="random"``: an object with ``integers(lo, hi)`` (e.g.
        the env's ``np_random``), asked once per association for the RB seed exactly as the
        package's ``sb3_mun.core.association.associate`` does; default ``random.Random(0)``-based
    """

    def __init__(self, cfg, rb_seed_rng=None) -> None:
        self.cfg = cfg
        self.n = cfg.n_uavs
        self.m = cfg.grid_m
        self.agents_all = [f"uav_{i}" for i in range(self.n)]
        self.r = cfg.altitude_m * math.tan(math.radians(cfg.aperture_deg) / 2.0)
        self._py_rng = random.Random(0)
        self.rb_seed_rng = rb_seed_rng
        self.agents: List[str] = []

    def _rb_seed(self) -> int:
        if self.cfg.rb_model != "random":
            return 0
        if self.rb_seed_rng is not None:
            return int(self.rb_seed_rng.integers(0, 2**31 - 1))
        return self._py_rng.randrange(0, 2**31 - 1)

    def reset(self, users, positions, density_map):
        """Start an episode on ``users`` ``(U, 2)`` (m) with UAVs at ``positions`` ``(I, 2)`` grid
        indices; ``density_map`` ``(M, M)`` is ``H2`` (heatmap mode) or the user counts (non-HM).
        """
        self.users = [(float(x), float(y)) for x, y in users]
        self.pos = [[int(a), int(b)] for a, b in positions]
        self.density = [[float(v) for v in row] for row in density_map]
        peak = max(max(row) for row in self.density)
        self.obs_map = ([[v / peak for v in row] for row in self.density] if peak > 0
                        else [row[:] for row in self.density])
        self.t = 0
        self.agents = list(self.agents_all)
        self._evaluate()
        return self._observations(), self._infos()

    def step(self, actions: Dict[str, int]):
        """Move (C4: a move off the area is void), associate, reward; PettingZoo 5-tuple."""
        if not self.agents:
            raise RuntimeError("step() on a finished episode")
        for i, agent in enumerate(self.agents_all):
            a = int(actions[agent])
            if not 0 <= a < 5:
                raise ValueError(f"actions[{agent!r}]={a}")
            nx, ny = self.pos[i][0] + MOVES[a][0], self.pos[i][1] + MOVES[a][1]
            if 0 <= nx < self.m and 0 <= ny < self.m:
                self.pos[i] = [nx, ny]
        self.t += 1
        self._evaluate()
        obs = self._observations()
        infos = self._infos()
        rewards = {a: self.rewards[i] for i, a in enumerate(self.agents_all)}
        done = self.t >= self.cfg.episode_steps
        terms = {a: False for a in self.agents}
        truncs = {a: done for a in self.agents}
        if done:
            self.agents = []
        return obs, rewards, terms, truncs, infos

    def _evaluate(self) -> None:
        cfg = self.cfg
        uavs = [(p[0] * cfg.cell_m, p[1] * cfg.cell_m) for p in self.pos]
        self.serving, self.rbs = literal_associate(self.users, uavs, cfg, self._rb_seed())
        served = [0] * self.n
        for s in self.serving:
            if s >= 0:
                served[s] += 1
        total = sum(served)
        self.served, self.served_total = served, total
        rewards = [cfg.alpha1 * served[i] + cfg.alpha2 * total / self.n for i in range(self.n)]
        if cfg.reward_mode == "heatmap":
            # density over the intersections within r of any UAV
            dens = 0.0
            for x in range(self.m):
                for y in range(self.m):
                    for i in range(self.n):
                        dx = (x - self.pos[i][0]) * cfg.cell_m
                        dy = (y - self.pos[i][1]) * cfg.cell_m
                        if math.sqrt(dx * dx + dy * dy) <= self.r:
                            dens += self.density[x][y]
                            break
            p_max = cfg.d_p * len(self.users) / self.n
            penalty = [0.0] * self.n
            for i in range(self.n):
                for j in range(self.n):
                    if i != j:
                        d = math.hypot((self.pos[i][0] - self.pos[j][0]) * cfg.cell_m,
                                       (self.pos[i][1] - self.pos[j][1]) * cfg.cell_m)
                        penalty[i] += max(0.0, (1.0 - d / (2.0 * self.r)) * p_max)
            rewards = [rewards[i] + cfg.alpha3 * dens - penalty[i] for i in range(self.n)]
        else:
            dens = 0.0
            penalty = [0.0] * self.n
        self.covered_density, self.penalty, self.rewards = dens, penalty, rewards

    def _observations(self) -> Dict[str, List[List[List[float]]]]:
        m = self.m
        counts = [[0.0] * m for _ in range(m)]
        for (x, y) in self.pos:
            counts[x][y] += 1.0
        out = {}
        for i, agent in enumerate(self.agents_all):
            own = [[0.0] * m for _ in range(m)]
            own[self.pos[i][0]][self.pos[i][1]] = 1.0
            out[agent] = [[row[:] for row in self.obs_map], own, [row[:] for row in counts]]
        return out

    def _infos(self) -> Dict[str, dict]:
        return {a: {"served": self.served[i], "served_total": self.served_total,
                    "covered_density": self.covered_density, "penalty": self.penalty[i],
                    "step": self.t}
                for i, a in enumerate(self.agents_all)}

"""Environment steps per second of ``MUNParallelEnv`` against the pure-Python reference.

Measures, in one process pinned to one core (OMP / MKL / OpenBLAS / numba threads = 1,
CPU affinity = one core where the OS allows), for each setting (default setting1 and
setting3) and each ``rb_model`` (default ``full_load`` and ``random``):

* ``steps``   -- ``env.step`` only, on one fixed UD, with fixed action sequences
  (episodes of ``episode_steps`` steps; the reset between episodes is not timed);
* ``+resets`` -- whole episodes ``reset()`` + ``episode_steps`` steps, the UD drawn at each
  reset from a 75-UD train pool whose heatmaps are cached per pool UD (as in training: the
  cache is warmed first, so no heatmap is computed while timing);

for the package (``ours``) and the literal per-user pure-Python ``sb3_mun/testing/literal_model.py``
(``ref``). Each measurement is repeated ``--repeats`` times; the repeats of both alternate,
and the table shows the best (and median) steps/s and the ratio ours/ref of the best. Targets: ours >= 20x
the reference and >= 5,000 steps/s.

Before timing, it checks that both implementations give identical per-UAV served counts,
totals, rewards, covered densities, penalties and observations (``np.allclose``) over
``--verify-episodes`` episodes per setting and rb_model, on the same UDs, start positions,
actions and (random mode) RB seeds.

Then, for each channel (``MUNConfig.channel`` and its forms, :data:`CHANNELS`), the
``steps`` case of the package on ``--channel-setting`` (default setting1, ``full_load``) against
the paper's channel at the same altitude in the same run, repeats alternating, after the
same check against the literal model (one episode per channel). Target: the expected-loss
forms at most 2x slower than the paper's channel (ratio >= 0.5).

Run: ``python bench/bench_env.py`` (about two minutes); options: ``--steps``, ``--ref-steps``,
``--repeats``, ``--settings``, ``--rb-models``, ``--channels NAME ...`` (``none``: skip),
``--channels-only``, ``--json PATH``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import random  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from gymnasium.utils import seeding  # noqa: E402

from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.core.heatmap import density_map  # noqa: E402
from sb3_mun.envs import MUNParallelEnv  # noqa: E402
from sb3_mun.testing.literal_model import LiteralMUN  # noqa: E402
from sb3_mun.uds import make_pool  # noqa: E402

TARGET_RATIO = 20.0
TARGET_STEPS_S = 5000.0
#: the channels timed against the paper's: name -> MUNConfig overrides (the 3GPP models end at
#: 300 m, so they fly there, against the paper's channel at 300 m)
CHANNELS = {
    "paper+shadowing": dict(shadowing_db=6.0),
    "suburban": dict(channel="al_hourani", channel_env="suburban"),
    "urban": dict(channel="al_hourani", channel_env="urban"),
    "dense_urban": dict(channel="al_hourani", channel_env="dense_urban"),
    "high_rise": dict(channel="al_hourani", channel_env="high_rise"),
    "high_rise sampled": dict(channel="al_hourani", channel_env="high_rise", channel_form="sampled"),
    "dense_urban sampled+shadow": dict(channel="al_hourani", channel_env="dense_urban", channel_form="sampled",
                                       shadowing_db=4.0),
    "3gpp_uma_av": dict(channel="3gpp_uma_av", altitude_m=300.0),
    "3gpp_umi_av": dict(channel="3gpp_umi_av", altitude_m=300.0),
    "3gpp_rma_av": dict(channel="3gpp_rma_av", altitude_m=300.0),
    "3gpp_umi_av sampled": dict(channel="3gpp_umi_av", altitude_m=300.0, channel_form="sampled"),
}
#: the expected forms, at most 2x slower than the paper's channel
TARGET_CHANNEL_RATIO = 0.5


def pin_one_core() -> str:
    """Pin this process to one CPU (the first allowed); returns a description."""
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError) as exc:  # not Linux
        return f"not pinned ({exc.__class__.__name__})"


def action_dicts(agents, n_episodes: int, steps: int, seed: int):
    """Fixed action sequences: ``n_episodes`` lists of ``steps`` ``{agent: action}`` dicts."""
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, 5, size=(n_episodes, steps, len(agents)))
    return [[{a: int(x) for a, x in zip(agents, row)} for row in ep] for ep in acts]


def start_positions(cfg: MUNConfig, n_episodes: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, cfg.grid_m, size=(n_episodes, cfg.n_uavs, 2))


# ---------------------------------------------------------------------------- verification
def verify(cfg: MUNConfig, pool: np.ndarray, n_episodes: int) -> dict:
    """Run both implementations side by side; raise on the first divergence."""
    env = MUNParallelEnv(cfg)
    T = cfg.episode_steps
    acts = action_dicts(env.possible_agents, n_episodes, T, seed=123)
    starts = start_positions(cfg, n_episodes, seed=456)
    n_checked = 0
    for ep in range(n_episodes):
        users = pool[ep % len(pool)]
        env.reset(seed=1000 + ep, options={"users": users, "uav_positions": starts[ep]})
        # the env draws one RB seed per association from np_random: give the reference a
        # generator in the same state (same seed) so both draw the same RB orders
        ref = LiteralMUN(cfg, rb_seed_rng=seeding.np_random(1000 + ep)[0])
        ref.reset(users, starts[ep], env.density)
        for t in range(T):
            o1, r1, te1, tr1, i1 = env.step(acts[ep][t])
            o2, r2, te2, tr2, i2 = ref.step(acts[ep][t])
            where = f"{cfg_name(cfg)} rb_model={cfg.rb_model} episode {ep} step {t + 1}"
            if not np.array_equal(env.uav_positions, np.array(ref.pos)):
                raise AssertionError(f"{where}: positions {env.uav_positions.tolist()} vs {ref.pos}")
            if not np.array_equal(env._serving, np.array(ref.serving)):
                raise AssertionError(f"{where}: serving differs")
            for a in env.possible_agents:
                checks = {
                    "served": (i1[a]["served"], i2[a]["served"]),
                    "served_total": (i1[a]["served_total"], i2[a]["served_total"]),
                    "reward": (r1[a], r2[a]),
                    "covered_density": (i1[a]["covered_density"], i2[a]["covered_density"]),
                    "penalty": (i1[a]["penalty"], i2[a]["penalty"]),
                    "observation": (o1[a], np.array(o2[a], dtype=np.float64)),
                    "truncation": (tr1[a], tr2[a]),
                    "termination": (te1[a], te2[a]),
                }
                for key, (x, y) in checks.items():
                    if not np.allclose(x, y):
                        raise AssertionError(f"{where} {a}: {key} ours={x!r} ref={y!r}")
            n_checked += 1
    return {"episodes": n_episodes, "steps": n_checked}


def cfg_name(cfg: MUNConfig) -> str:
    for name, over in MUNConfig.PRESETS.items():
        if all(getattr(cfg, k) == v for k, v in over.items()):
            return name
    return "custom"


# ---------------------------------------------------------------------------- timing
def time_steps_ours(cfg, users, n_steps, seed=0) -> float:
    """steps/s of env.step alone on one UD (resets between episodes not timed)."""
    env = MUNParallelEnv(cfg)
    T = cfg.episode_steps
    n_ep = max(1, n_steps // T)
    acts = action_dicts(env.possible_agents, n_ep, T, seed)
    starts = start_positions(cfg, n_ep, seed + 1)
    env.reset(seed=seed)
    elapsed = 0.0
    for ep in range(n_ep):
        # the fixed UD at a fixed start (this reset, which recomputes its heatmap, is not timed)
        env.reset(options={"users": users, "uav_positions": starts[ep]})
        seq = acts[ep]
        t0 = time.perf_counter()
        for a in seq:
            env.step(a)
        elapsed += time.perf_counter() - t0
    return n_ep * T / elapsed


def time_steps_ref(cfg, users, dens, n_steps, seed=0) -> float:
    ref = LiteralMUN(cfg)
    T = cfg.episode_steps
    n_ep = max(1, n_steps // T)
    acts = action_dicts(ref.agents_all, n_ep, T, seed)
    starts = start_positions(cfg, n_ep, seed + 1)
    users_l = users.tolist()
    dens_l = dens.tolist()
    elapsed = 0.0
    for ep in range(n_ep):
        ref.reset(users_l, starts[ep].tolist(), dens_l)
        seq = acts[ep]
        t0 = time.perf_counter()
        for a in seq:
            ref.step(a)
        elapsed += time.perf_counter() - t0
    return n_ep * T / elapsed


def time_episodes_ours(cfg, pool, n_steps, seed=0) -> float:
    """steps/s of whole episodes (reset from the cached pool + steps)."""
    env = MUNParallelEnv(cfg, ud_pool=pool)
    env.reset(seed=seed)
    guard = 0
    while len(env._pool_maps) < len(pool) and guard < 100 * len(pool):  # warm the cache
        env.reset()
        guard += 1
    T = cfg.episode_steps
    n_ep = max(1, n_steps // T)
    acts = action_dicts(env.possible_agents, n_ep, T, seed)
    t0 = time.perf_counter()
    for ep in range(n_ep):
        env.reset()
        for a in acts[ep]:
            env.step(a)
    return n_ep * T / (time.perf_counter() - t0)


def time_episodes_ref(cfg, pool_lists, dens_lists, n_steps, seed=0) -> float:
    ref = LiteralMUN(cfg)
    rng = random.Random(seed)
    T = cfg.episode_steps
    n_ep = max(1, n_steps // T)
    acts = action_dicts(ref.agents_all, n_ep, T, seed)
    m, n = cfg.grid_m, cfg.n_uavs
    t0 = time.perf_counter()
    for ep in range(n_ep):
        k = rng.randrange(len(pool_lists))
        pos = [[rng.randrange(m), rng.randrange(m)] for _ in range(n)]
        ref.reset(pool_lists[k], pos, dens_lists[k])
        for a in acts[ep]:
            ref.step(a)
    return n_ep * T / (time.perf_counter() - t0)


def interleaved(ours, ref, repeats: int, ref_repeats: int):
    """Alternate the repeats of both (so load drift hits both alike); ``((best, median), ...)``."""
    a, b = [], []
    for r in range(max(repeats, ref_repeats)):
        if r < repeats:
            a.append(ours(r))
        if r < ref_repeats:
            b.append(ref(r))
    return (max(a), statistics.median(a)), (max(b), statistics.median(b))


def channel_rows(setting: str, names, steps: int, repeats: int, pool_size: int) -> list:
    """Each channel's env steps/s against the paper's channel at its altitude, repeats alternating."""
    rows = []
    for name in names:
        over = CHANNELS[name]
        cfg = MUNConfig.preset(setting, **over)
        paper = MUNConfig.preset(setting, altitude_m=cfg.altitude_m)
        pool = make_pool(cfg, pool_size, seed=0, split="train")
        verify(cfg, pool, 1)
        users = pool[0]
        for c in (cfg, paper):  # warm-up (numba cache load / JIT)
            time_steps_ours(c, users, c.episode_steps * 2)
        (cb, cm), (pb, pm) = interleaved(lambda r: time_steps_ours(cfg, users, steps, r),
                                         lambda r: time_steps_ours(paper, users, steps, r), repeats, repeats)
        expected = cfg.channel_form == "expected" and cfg.shadowing_db == 0
        rows.append(dict(channel=name, setting=setting, altitude_m=cfg.altitude_m, best=cb, median=cm,
                         paper_best=pb, paper_median=pm, ratio=cb / pb, expected_form=expected))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="+", default=["setting1", "setting3"])
    ap.add_argument("--rb-models", nargs="+", default=["full_load", "random"],
                    choices=["full_load", "random"])
    ap.add_argument("--steps", type=int, default=3000, help="env steps per measurement (ours)")
    ap.add_argument("--ref-steps", type=int, default=300, help="steps per measurement (reference)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per measurement (ours)")
    ap.add_argument("--ref-repeats", type=int, default=3, help="repeats per measurement (reference)")
    ap.add_argument("--pool", type=int, default=75, help="UDs in the reset pool")
    ap.add_argument("--verify-episodes", type=int, default=4)
    ap.add_argument("--no-pin", action="store_true", help="do not set the CPU affinity")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--channels", nargs="+", default=list(CHANNELS), choices=list(CHANNELS) + ["none"],
                    help="channels timed against the paper's (none: skip)")
    ap.add_argument("--channel-setting", default="setting1", help="the setting the channels are timed on")
    ap.add_argument("--channels-only", action="store_true", help="skip the comparison with the reference")
    args = ap.parse_args(argv)
    channels = [c for c in args.channels if c != "none"]

    pin = "not pinned (--no-pin)" if args.no_pin else pin_one_core()
    print(f"bench_env: one process, {pin}; OMP/MKL/OpenBLAS/NUMBA threads = 1; "
          f"best (median) of {args.repeats} (ours) / {args.ref_repeats} (ref) repeats")
    results = []
    for name in ([] if args.channels_only else args.settings):
        for mode in args.rb_models:
            cfg = MUNConfig.preset(name, rb_model=mode)
            pool = make_pool(cfg, args.pool, seed=0, split="train")
            t0 = time.perf_counter()
            ver = verify(cfg, pool, args.verify_episodes)
            print(f"verified {name} {mode}: {ver['steps']} steps over {ver['episodes']} episodes "
                  f"identical (served, rewards, density, penalty, obs) "
                  f"[{time.perf_counter() - t0:.1f} s]")
            users = pool[0]
            dens = density_map(users, cfg)
            pool_lists = [u.tolist() for u in pool]
            dens_lists = [density_map(u, cfg).tolist() for u in pool]
            # warm-up (numba cache load / JIT) before any timing
            time_steps_ours(cfg, users, cfg.episode_steps * 2)
            rows = {
                "steps": interleaved(lambda r: time_steps_ours(cfg, users, args.steps, r),
                                     lambda r: time_steps_ref(cfg, users, dens, args.ref_steps, r),
                                     args.repeats, args.ref_repeats),
                "+resets": interleaved(lambda r: time_episodes_ours(cfg, pool, args.steps, r),
                                       lambda r: time_episodes_ref(cfg, pool_lists, dens_lists,
                                                                   args.ref_steps, r),
                                       args.repeats, args.ref_repeats),
            }
            for case, ((ob, om), (rb, rm)) in rows.items():
                results.append(dict(setting=name, rb_model=mode, case=case, ours_best=ob, ours_median=om,
                                    ref_best=rb, ref_median=rm, ratio=ob / rb,
                                    verified_steps=ver["steps"]))

    t0 = time.perf_counter()
    crows = channel_rows(args.channel_setting, channels, args.steps, args.repeats, args.pool) if channels else []
    if crows:
        print(f"verified {len(crows)} channels against the literal model, timed them [{time.perf_counter() - t0:.1f} s]")

    if results:
        print()
        hdr = (f"{'setting':9} {'rb_model':9} {'case':8} {'ours steps/s':>20} {'ref steps/s':>18} "
               f"{'ours/ref':>9}  targets (>= {TARGET_RATIO:.0f}x, >= {TARGET_STEPS_S:.0f}/s)")
        print(hdr)
        print("-" * len(hdr))
    for r in results:
        ok_ratio = r["ratio"] >= TARGET_RATIO
        ok_speed = r["ours_best"] >= TARGET_STEPS_S
        print(f"{r['setting']:9} {r['rb_model']:9} {r['case']:8} "
              f"{r['ours_best']:9.0f} ({r['ours_median']:7.0f}) {r['ref_best']:7.0f} ({r['ref_median']:7.0f}) "
              f"{r['ratio']:8.1f}x  {'ok' if ok_ratio else 'MISS'} / {'ok' if ok_speed else 'MISS'}")
    if crows:
        print()
        hdr = (f"{'channel (' + args.channel_setting + ', full_load)':30} {'H (m)':>5} {'steps/s':>17} "
               f"{'paper steps/s':>17} {'ratio':>6}  target (expected forms >= {TARGET_CHANNEL_RATIO:g})")
        print(hdr)
        print("-" * len(hdr))
        for r in crows:
            mark = ("ok" if r["ratio"] >= TARGET_CHANNEL_RATIO else "MISS") if r["expected_form"] else "-"
            print(f"{r['channel']:30} {r['altitude_m']:5.0f} {r['best']:8.0f} ({r['median']:6.0f}) "
                  f"{r['paper_best']:8.0f} ({r['paper_median']:6.0f}) {r['ratio']:6.2f}  {mark}")
    if args.json is not None:
        args.json.write_text(json.dumps({"pin": pin, "results": results, "channels": crows}, indent=2))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""SB3 DQN training throughput and per-decision inference latency, per architecture.

For each architecture (default ``cpu`` and ``paper``) and each ``--amp`` mode, in one
process:

* ``train steps/s``: env timesteps per second of ``model.learn`` on the parameter-shared
  setting-1 vec env with the YAML hyperparameters (gradient updates included), after
  ``learning_starts`` so every measured vec step trains;
* ``grad step ms``: one DQN gradient step (batch ``batch_size``) alone;
* ``latency ms``: one greedy decision of one UAV (``predict`` on a batch of 1);

and the ratio of each architecture to the ``cpu`` fp32 reference measured in the same run.

Run: ``python bench/bench_train.py`` (a few minutes; ``--archs cpu`` for a quick one,
``--amp none bf16`` to time bfloat16 autocast, ``--threads 2``).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Dict, List

import numpy as np
import torch

from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.config import MUNConfig
from sb3_mun.dqn.dqn import MUNDQN
from sb3_mun.dqn.hyperparams import dqn_arguments
from sb3_mun.envs.vec_env import make_vec_env
from sb3_mun.policies import ResNetExtractor, arch_kwargs
from sb3_mun.uds import PAPER_POOL_SIZE, paper_pool


def build(arch: str, amp: str, seed: int = 0) -> MUNDQN:
    hp = load_hyperparams(["setting1"])
    cfg = MUNConfig.preset("setting1")
    venv = make_vec_env(cfg, n_envs=int(hp["n_envs"]), seed=seed,
                        ud_pool=paper_pool(["setting1"], "train", PAPER_POOL_SIZE), reward_scale=hp["reward_scale"])
    kwargs = dqn_arguments(hp)
    kwargs["learning_starts"] = 600
    model = MUNDQN("CnnPolicy", venv, seed=seed, device="cpu", policy_kwargs=dict(
        features_extractor_class=ResNetExtractor, features_extractor_kwargs=arch_kwargs(arch),
        normalize_images=False), **kwargs)
    model.amp = None if amp == "none" else amp
    return model


def measure(arch: str, amp: str, timesteps: int, repeats: int) -> Dict[str, float]:
    model = build(arch, amp)
    model.learn(model.learning_starts + model.n_envs * 4)  # fill past learning_starts, warm up
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.learn(timesteps, reset_num_timesteps=False)
        rates.append(timesteps / (time.perf_counter() - t0))
    grads = []
    for _ in range(max(3, repeats)):
        t0 = time.perf_counter()
        model.train(gradient_steps=1, batch_size=model.batch_size)
        grads.append(time.perf_counter() - t0)
    obs = model.observation_space.sample()[None]
    model.predict(obs, deterministic=True)
    lat = []
    for _ in range(50):
        t0 = time.perf_counter()
        model.predict(obs, deterministic=True)
        lat.append(time.perf_counter() - t0)
    model.env.close()
    return {"arch": arch, "amp": amp, "train_steps_per_s": max(rates),
            "grad_step_ms": 1e3 * min(grads), "latency_ms": 1e3 * float(np.median(lat))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--archs", nargs="+", default=["cpu", "paper"])
    parser.add_argument("--amp", nargs="+", default=["none"], choices=["none", "bf16"])
    parser.add_argument("--timesteps", type=int, default=600, help="timesteps per timed learn() call")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    rows: List[Dict[str, float]] = []
    for arch in args.archs:
        for amp in args.amp:
            rows.append(measure(arch, amp, args.timesteps, args.repeats))
            print(f"measured {arch}/{amp}", flush=True)
    ref = rows[0]
    print(f"\ntorch threads: {torch.get_num_threads()}; reference row: {ref['arch']}/{ref['amp']}")
    print(f"{'arch':6s} {'amp':5s} {'train steps/s':>14s} {'ratio':>7s} {'grad step ms':>13s} "
          f"{'ratio':>7s} {'latency ms':>11s} {'ratio':>7s}")
    for r in rows:
        print(f"{r['arch']:6s} {r['amp']:5s} {r['train_steps_per_s']:14.1f} "
              f"{r['train_steps_per_s'] / ref['train_steps_per_s']:7.2f} {r['grad_step_ms']:13.1f} "
              f"{r['grad_step_ms'] / ref['grad_step_ms']:7.2f} {r['latency_ms']:11.2f} "
              f"{r['latency_ms'] / ref['latency_ms']:7.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()

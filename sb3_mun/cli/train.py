"""``sb3-mun-train`` (and the repository's ``train.py``): train a policy on a preset with a method.

    sb3-mun-train --setting setting1
    sb3-mun-train --setting setting1,setting2 --total-timesteps 2000000
    sb3-mun-train --setting setting3 --reward-mode non_hm --arch paper --device cuda
    sb3-mun-train --resume runs/setting1_hm_0
    sb3-mun-train --setting general --max-minutes 60      # one policy for 2-6 UAVs, any UD (teacher)
    sb3-mun-train --setting general --method dqn          # the same with plain MA-CDQL

See ``sb3-mun-train --help`` and the default hyperparameters, ``sb3_mun/hyperparams/dqn.yml``
and ``teacher.yml``.

Ctrl-C and SIGTERM (what SLURM, Kubernetes, systemd and ``docker stop`` send) end a command
the same way (:mod:`sb3_mun.common.signals`): a run saves ``final_model.zip`` and a checkpoint,
a seed sweep passes the signal on to its runs and records them as interrupted, a study's
trial in training saves and ends as FAIL. Exit codes: 0 done, 1 a seed sweep with failed
runs, 2 bad input, 130 stopped by Ctrl-C (SIGINT), 143 stopped by SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, Dict, List, Optional

from sb3_mun.cli import HelpFormatter, csv_list, parse_params, threads_per_worker
from sb3_mun.cli.checks import MAX_COUNT, MAX_ENV_COPIES, MAX_SEED, check_folders, check_ranges, machine_bound
from sb3_mun.common.signals import (
    SIGINT_EXIT_CODE,
    SIGTERM_EXIT_CODE,
    Terminated,
    exit_code,
    interrupt_of,
    terminate_as_interrupt,
)

#: the exit codes of ``sb3-mun-train``, as ``--help`` lists them
EXIT_CODES = (f"exit codes: 0 done; 1 a seed sweep with failed runs; 2 bad input; {SIGINT_EXIT_CODE} "
              f"stopped by Ctrl-C (SIGINT); {SIGTERM_EXIT_CODE} stopped by SIGTERM. Ctrl-C and SIGTERM "
              "(SLURM, Kubernetes, systemd) end a command alike: a run saves final_model.zip and a "
              "checkpoint (--resume continues it), a sweep passes the signal on to its runs, a study's "
              "running trial saves and ends as failed (the same command continues)")


def build_parser(prog: Optional[str] = None) -> argparse.ArgumentParser:
    """The options of ``sb3-mun-train``.

    :param prog: program name in messages (default: from ``sys.argv[0]``)
    """
    from sb3_mun.policies import ARCH_PRESETS

    p = argparse.ArgumentParser(prog=prog, description="Train one parameter-shared policy over all UAVs "
                                                       "(MA-CDQL, or teacher-guided).",
                                epilog=EXIT_CODES, formatter_class=HelpFormatter, allow_abbrev=False)
    p.add_argument("--setting", default=None,
                   help="preset(s), comma separated (default setting1; a resumed run: its own): "
                        "setting1, setting2, setting3; "
                        "setting1,setting2 mixes their training pools (the paper's 3-UAV set); "
                        "setting1,setting3 trains one policy on 3 and 5 UAVs; general: the general "
                        "policy (2-6 UAVs, the broad UD stream)")
    p.add_argument("--method", default=None, choices=["dqn", "teacher"],
                   help="dqn: MA-CDQL, SB3's DQN on the reward (default of setting1-3); teacher: "
                        "DAgger on the best-known placements (default of general, which it needs)")
    p.add_argument("--n-jobs", type=int, default=None,
                   help="processes for the best-known placements of a run on the stream (teacher "
                        "and validation; default 2); with --optimize: worker processes of the "
                        "study on this machine (default 1)")
    p.add_argument("--reward-mode", default=None, choices=["heatmap", "non_hm"],
                   help="heatmap state + density reward (w/ HM, the default) or user counts (non-HM "
                        "ablation)")
    p.add_argument("--arch", default=None, choices=list(ARCH_PRESETS),
                   help="network: cpu preset, the paper's 64x3x6 ResNet or the general policy's "
                        "(default: the hyperparameters' arch)")
    p.add_argument("--device", default="auto", help="auto, cpu or cuda")
    p.add_argument("--total-timesteps", type=int, default=None,
                   help="timesteps of a DQN run (transitions over all UAVs); default: hyperparams "
                        "n_timesteps")
    p.add_argument("--seed", type=int, default=None, help="seed (default 0)")
    p.add_argument("--n-envs", type=int, default=None, help="env copies (default: hyperparams)")
    p.add_argument("--num-cpus", type=int, default=0, help="sampling processes (0: this process)")
    p.add_argument("--tensorboard-log", default="runs", help="base folder of runs")
    p.add_argument("--run-dir", default=None,
                   help="run folder; one that holds a run is refused unless --overwrite (default: "
                        "<tensorboard-log>/<setting>_<mode>_<seed>, or the first free "
                        "<...>_<seed>_1, _2, ... when that one holds a run)")
    p.add_argument("--save-freq", type=int, default=None, help="timesteps between checkpoints (default 100000)")
    p.add_argument("--eval-freq", type=int, default=None,
                   help="timesteps between evaluations (they pick best_model.zip; default 50000)")
    p.add_argument("--n-eval-uds", type=int, default=None,
                   help="UDs per setting in each evaluation (default 25, at most the pool's 75)")
    p.add_argument("--eval-pool", default=None, choices=["val", "test"],
                   help="pool of the evaluations: val (disjoint from train and test; default of a "
                        "new run) or test (the paper's test pool); a resumed run "
                        "keeps its own")
    p.add_argument("--resume", default=None,
                   help="run folder (its last checkpoint: a DQN run's timestep, a teacher-guided "
                        "run's round) or a DQN checkpoint .zip to continue, with the settings its "
                        "config.yaml records; a flag given again must match, except --total-timesteps, "
                        "--max-minutes, --save-freq and --eval-freq: a change, printed and appended to "
                        "config.yaml's history")
    p.add_argument("--hyperparams", default=None,
                   help="hyperparameter YAML (default: the method's sb3_mun/hyperparams/dqn.yml or "
                        "teacher.yml)")
    p.add_argument("--mun", nargs="*", default=None, metavar="KEY=VALUE",
                   help="override MUNConfig fields of the scenario, e.g. --mun d_p=1.0 coh_r_m=200, "
                        "or a YAML file of them (a study's best_mun.yml)")
    p.add_argument("--params", nargs="*", default=None, metavar="KEY=VALUE",
                   help="override hyperparameters, e.g. --params learning_rate=1e-4 n_steps=3, or a "
                        "YAML file of them")
    p.add_argument("--rb-model", default=None, choices=["full_load", "random"],
                   help="resource-block model (default full_load)")
    p.add_argument("--amp", default="none", choices=["none", "bf16"],
                   help="bfloat16 autocast of the gradient updates")
    p.add_argument("--init-model", default=None, metavar="PATH",
                   help="a teacher-guided run starts from this model's weights (a .zip or a model folder "
                        "such as models/general: the same network and observation; a fine-tuning), e.g. "
                        "on city scenes: --params 'radio_maps=[etoile,florence]' --mun altitude_m=120")
    p.add_argument("--max-minutes", type=float, default=None,
                   help="stop after this much wall time, then evaluate and save as usual (a "
                        "teacher-guided run's budget; default: its hyperparameters' max_minutes)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: torch's choice, all cores)")
    p.add_argument("--no-progress-bar", action="store_true", help="no SB3 progress bar (logs, CI)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="compute DAgger's state collection, the teacher's labels and the validation's "
                        "placements on the Ray cluster at ADDRESS ('auto': the one `ray start --head` "
                        "started here; HOST:PORT) instead of --n-jobs processes: the same run; with "
                        "--seeds: each seed's run is a task there (pip install 'sb3_mun[cluster]')")
    sweep = p.add_argument_group("seed sweeps")
    sweep.add_argument("--seeds", default=None,
                       help="train the same configuration once per seed, e.g. 0,1,2 or 0-4: runs "
                            "<run-dir>/seed_<s> (default run-dir: <tensorboard-log>/sweeps/"
                            "<setting>_<mode>), a sweep.json beside them; the same command again "
                            "continues the sweep; evaluate the folder with sb3-mun-evaluate --model")
    sweep.add_argument("--n-workers", type=int, default=1,
                       help="with --seeds: runs at the same time (one process each, "
                            "--threads <cores / n-workers> unless given); with --ray the cluster "
                            "runs as many as its CPUs hold (--threads 1 unless given)")
    opt = p.add_argument_group("hyperparameter studies (Optuna)")
    opt.add_argument("--optimize", action="store_true",
                     help="run trials of an Optuna study instead of one run: each trial a run "
                          "folder <run-dir>/trial_<n> (default run-dir: <tensorboard-log>/studies/"
                          "<study-name>) of --total-timesteps; the same command on any number of "
                          "machines works on one study through --storage")
    opt.add_argument("--n-trials", type=int, default=20, help="trials of each worker")
    opt.add_argument("--max-total-trials", type=int, default=None,
                     help="trials of the whole study (all workers, all machines)")
    opt.add_argument("--study-name", default=None, help="default: <setting>[_teacher]_<mode>_<search>")
    opt.add_argument("--storage", default=None,
                     help="SQLAlchemy URL (sqlite:///study.db, postgresql://user:pass@host/db, "
                          "mysql://...) or a journal file path ending in .log (safe on a shared "
                          "file system); default: <run-dir>/study.log")
    opt.add_argument("--sampler", default="tpe", choices=["tpe", "random"])
    opt.add_argument("--pruner", default="median", choices=["median", "none"])
    opt.add_argument("--n-startup-trials", type=int, default=5,
                     help="trials before TPE models the space and the median pruner prunes")
    opt.add_argument("--n-evaluations", type=int, default=4,
                     help="evaluations per trial, each reported to the pruner (mean final served "
                          "users on the validation pool)")
    opt.add_argument("--search", default=None, choices=["dqn", "teacher", "reward", "heatmap", "all"],
                     help="search space: the method's hyperparameters (dqn or teacher, the default), "
                          "the reward's alpha1-3 and d_p (dqn), the heatmap's coh_r_m, broad_r and "
                          "heatmap_iters, or all of the method's (docs/training.md)")
    opt.add_argument("--heartbeat-s", type=int, default=60,
                     help="heartbeat of running trials (s); a trial silent for 3x this (a killed "
                          "worker's) is marked failed")
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh in the run folder even if it holds a run (--run-dir or the "
                        "default name)")
    return p


def main(argv: Optional[List[str]] = None, prog: Optional[str] = None) -> int:
    """Run ``sb3-mun-train``; returns the exit code: 0 done, 1 a seed sweep with failed runs,
    2 bad input (``SystemExit``), 130 stopped by Ctrl-C, 143 stopped by SIGTERM (SIGTERM is
    handled as Ctrl-C while the command runs: :func:`sb3_mun.common.signals.terminate_as_interrupt`).

    :param argv: the arguments (default: ``sys.argv[1:]``)
    :param prog: program name in messages (default: from ``sys.argv[0]``)
    """
    parser = build_parser(prog)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    with terminate_as_interrupt():
        try:
            check_args(args)
            return _run(args, argv)
        except (ValueError, FileNotFoundError, FileExistsError) as exc:
            parser.exit(2, f"{parser.prog}: error: {exc}\n")
        except (KeyboardInterrupt, SystemError) as exc:
            interrupt = interrupt_of(exc)  # an interrupt that reached Python inside an extension
            if interrupt is None:
                raise
            code = exit_code(interrupt)
            if isinstance(interrupt, Terminated):
                print(f"{parser.prog}: {interrupt}: stopped (exit {code})", file=sys.stderr, flush=True)
            return code


def check_args(args: argparse.Namespace) -> None:
    """The options' ranges and output folders (:mod:`sb3_mun.cli.checks`), before any compute.

    :param args: the parsed options
    :raises ValueError: one line naming the flag and the value
    """
    from sb3_mun.uds import PAPER_POOL_SIZE

    machine = f"{machine_bound()}: four per core of this machine"
    check_ranges(args, {
        "total_timesteps": (1, MAX_COUNT, ""), "seed": (0, MAX_SEED, "numpy's and torch's seeds"),
        "n_envs": (1, MAX_ENV_COPIES, "env copies"), "num_cpus": (0, machine_bound(), machine),
        "n_jobs": (1, machine_bound(), machine), "save_freq": (1, MAX_COUNT, ""), "eval_freq": (1, MAX_COUNT, ""),
        "n_eval_uds": (1, PAPER_POOL_SIZE, "the UDs of an evaluation pool per setting"),
        "max_minutes": (0.0, 10.0**7, ""), "threads": (1, machine_bound(), machine),
        "n_workers": (1, machine_bound(), machine), "n_trials": (1, MAX_COUNT, ""),
        "max_total_trials": (1, MAX_COUNT, ""), "n_startup_trials": (0, MAX_COUNT, ""),
        "n_evaluations": (1, MAX_COUNT, ""), "heartbeat_s": (1, 10**7, "")})
    if args.setting is not None and not csv_list(args.setting):
        raise ValueError(f"--setting={args.setting!r}: name at least one preset")
    check_folders([("--tensorboard-log", args.tensorboard_log), ("--run-dir", args.run_dir)])
    if not args.optimize:
        for flag, value in (("--storage", args.storage), ("--study-name", args.study_name),
                            ("--search", args.search), ("--max-total-trials", args.max_total_trials)):
            if value is not None:
                raise ValueError(f"{flag}={value!r}: a study's option, only with --optimize")
    if args.storage is not None:
        from sb3_mun.experiment.study_storage import check_storage

        check_storage(args.storage)


def _run(args: argparse.Namespace, argv: List[str]) -> int:
    """The command of the parsed options; returns its exit code."""
    if args.seeds is not None:
        return _seed_sweep(args, argv)
    overrides = parse_params(args.params)
    mun = parse_params(args.mun, "--mun")
    settings = csv_list(args.setting) if args.setting is not None else None
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    if args.ray is not None:
        if args.optimize:
            raise ValueError("--ray: a study's workers share their study through --storage, not Ray")
        _connect(args.ray, share=True)
    if args.optimize:
        return _optimize(args, settings, overrides)
    from sb3_mun.experiment.manager import TrainConfig, train

    train(TrainConfig(**train_kwargs(args, settings), run_dir=args.run_dir, resume=args.resume,
                      overrides=overrides, progress_bar=not args.no_progress_bar, overwrite=args.overwrite,
                      mun_overrides=mun, init_model=args.init_model))
    return 0


def _connect(address: str, share: bool) -> None:
    """Connect to the Ray cluster at ``address``; ``share``: every runner of this process then
    uses it (:func:`sb3_mun.common.runner.use_ray`).

    :raises ValueError: no cluster there, or Ray is not installed
    """
    from sb3_mun.common.runner import connect_ray, use_ray

    try:
        (use_ray if share else connect_ray)(address)
    except (ConnectionError, RuntimeError) as exc:
        raise ValueError(f"--ray {address}: {exc}") from None


def train_kwargs(args: argparse.Namespace, settings: Optional[List[str]]) -> Dict[str, Any]:
    """The :class:`sb3_mun.experiment.manager.TrainConfig` fields of the options that every run of a command
    shares (not the run folder, resume, overrides or progress bar)."""
    return dict(settings=settings, method=args.method, reward_mode=args.reward_mode, arch=args.arch,
                total_timesteps=args.total_timesteps, seed=args.seed, n_envs=args.n_envs,
                device=args.device, tensorboard_log=args.tensorboard_log,
                save_freq=args.save_freq, eval_freq=args.eval_freq, n_eval_uds=args.n_eval_uds,
                eval_pool=args.eval_pool, hyperparams=args.hyperparams, rb_model=args.rb_model,
                num_cpus=args.num_cpus, amp=None if args.amp == "none" else args.amp,
                max_minutes=args.max_minutes, n_jobs=2 if args.n_jobs is None else args.n_jobs)


def _optimize(args: argparse.Namespace, settings: List[str], overrides: Dict[str, Any]) -> int:
    """``--optimize``: :func:`sb3_mun.experiment.optimize.optimize` over this command's run options."""
    from pathlib import Path

    from sb3_mun.common.hyperparams import load_hyperparams
    from sb3_mun.common.run_folder import run_name
    from sb3_mun.experiment.manager import resolve_method
    from sb3_mun.experiment.optimize import StudySpec, optimize
    from sb3_mun.experiment.study_storage import StorageUnavailable

    settings = settings or ["setting1"]
    method = resolve_method(settings, args.method)
    for flag, value in (("--seeds", args.seeds), ("--resume", args.resume)):
        if value is not None:
            raise ValueError(f"{flag}: not with --optimize (a study resumes itself: run the same command again)")
    n_jobs = 1 if args.n_jobs is None else args.n_jobs
    search = args.search or ("teacher" if method == "teacher" else "dqn")
    stem = run_name(settings, args.reward_mode or "heatmap", 0, method if method == "teacher" else None).rsplit("_", 1)[0]
    name = args.study_name or f"{stem}_{search}"
    study_dir = Path(args.run_dir) if args.run_dir else Path(args.tensorboard_log) / "studies" / name
    kwargs = dict(train_kwargs(args, settings), method=method, n_jobs=1)
    hp = load_hyperparams(settings, args.hyperparams, overrides, method)
    if method == "dqn" and kwargs["total_timesteps"] is None:
        kwargs["total_timesteps"] = int(hp["n_timesteps"])
    if method == "teacher" and kwargs["max_minutes"] is None:
        kwargs["max_minutes"] = float(hp["max_minutes"])
    spec = StudySpec(study_name=name, study_dir=study_dir,
                     storage=args.storage or str(study_dir / "study.log"), train_kwargs=kwargs,
                     overrides=overrides, mun_overrides=parse_params(args.mun, "--mun"), search=search,
                     n_evaluations=args.n_evaluations, sampler=args.sampler, pruner=args.pruner,
                     n_startup_trials=args.n_startup_trials, heartbeat_s=args.heartbeat_s,
                     threads=args.threads or threads_per_worker(n_jobs))
    budget = (f"{kwargs['max_minutes']:g} min" if method == "teacher" else f"{kwargs['total_timesteps']} timesteps")
    print(f"study {name}: {spec.storage}, trials in {study_dir}/trial_<n>, {n_jobs} worker(s) here, "
          f"method {method}, search {search}, {budget} per trial", flush=True)
    try:
        summary = optimize(spec, n_trials=args.n_trials, max_total_trials=args.max_total_trials, n_jobs=n_jobs)
    except StorageUnavailable as exc:
        raise ValueError(f"--storage: {exc}") from None
    states = ", ".join(f"{n} {s.lower()}" for s, n in sorted(summary["n_trials"].items()))
    best = summary["best"]
    print(f"study {name}: {states}"
          + (f"; best trial {best['number']}: {best['value']:.4g} {spec.score_name}, report {study_dir / 'report.md'}"
             if best else "; no complete trial yet"))
    return 0


def _seed_sweep(args: argparse.Namespace, argv: List[str]) -> int:
    """``--seeds``: :class:`sb3_mun.experiment.seed_sweep.SeedSweep` over this command's other options."""
    from sb3_mun.common.run_folder import run_name
    from sb3_mun.config import on_stream
    from sb3_mun.experiment.manager import resolve_method
    from sb3_mun.experiment.seed_sweep import PER_RUN_OPTIONS, SeedSweep, parse_seeds, strip_options

    seeds = parse_seeds(args.seeds)
    if args.optimize:
        raise ValueError("--seeds and --optimize: a study tunes at one seed; sweep the best "
                         "parameters over seeds afterwards (--hyperparams/--mun from its report)")
    if args.resume is not None:
        raise ValueError("--resume: a sweep resumes its runs itself; run the same --seeds command again")
    if args.n_workers < 1:
        raise ValueError(f"--n-workers={args.n_workers}: must be >= 1")
    settings = csv_list(args.setting or "setting1")
    shared = strip_options(argv, PER_RUN_OPTIONS)
    method = resolve_method(settings, args.method)
    # on a cluster: one torch thread per run unless given, the run's CPUs held for its task
    threads = args.threads or (1 if args.ray is not None else threads_per_worker(args.n_workers))
    if args.threads is None:
        shared += ["--threads", str(threads)]
    if not args.no_progress_bar:
        shared.append("--no-progress-bar")
    labellers = (2 if args.n_jobs is None else args.n_jobs) if method == "teacher" else 1
    if args.ray is not None:
        _connect(args.ray, share=False)
    # the runs' own default name without the seed (general_<method>_<mode> for the general policy)
    stream = on_stream(settings)
    name = run_name(settings, args.reward_mode or "heatmap", 0, method if stream else None).rsplit("_", 1)[0]
    from pathlib import Path

    sweep_dir = Path(args.run_dir) if args.run_dir else Path(args.tensorboard_log) / "sweeps" / name
    state = SeedSweep(shared, seeds, sweep_dir, n_workers=args.n_workers, ray_address=args.ray,
                      cpus_per_run=max(threads, labellers)).run()
    failed = sorted(r["seed"] for r in state["runs"].values() if r["state"] != "done")
    print(f"sweep {sweep_dir}: {len(state['runs']) - len(failed)} of {len(state['runs'])} runs done"
          + (f"; failed: seeds {failed} (see {sweep_dir}/logs)" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""``sb3-mun-evaluate`` (and the repository's ``evaluate.py``): evaluate MA-CDQL models against
K-means, greedy, best-known and random placements.

    sb3-mun-evaluate                                   # the shipped models in models/
    sb3-mun-evaluate --model runs/setting1_hm_0/best_model.zip
    sb3-mun-evaluate --model A.zip --model B.zip --setting setting1 --pool test --n-uds 25
    sb3-mun-evaluate --model A.zip --ud ring --n-uavs 4 --kmeans-start --gif
    sb3-mun-evaluate --benchmark-only --mun channel=al_hourani channel_env=high_rise
    sb3-mun-evaluate --channels                        # the general policy under each channel
    sb3-mun-evaluate --cities                          # over real cities, ray-traced radio maps

Prints the paper's Table II layout (rows K-means / models / "<model> + sym" (the model's
Q-values averaged over the area's 8 rotations/reflections; --no-symmetrize drops them) /
greedy / best known / random,
columns trS1 trS2 trS3 teS1 teS2 teS3; mean ± 95 % CI over UDs, % of best known, W/T/L
against K-means) and writes results.json, results.csv and the figures into
``evaluations/<name>/`` (``<name>``: the first model's run folder, or ``shipped``; a new
``<name>_1``, ``<name>_2``, ... when that folder exists) or ``--out``.
See sb3_mun.evaluation.loop for the protocol.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from sb3_mun.cli import HelpFormatter, csv_list, parse_params
from sb3_mun.cli.checks import flags_of
from sb3_mun.cli.evaluate_cells import BENCHMARK_FLAGS, benchmark_cells_of, benchmark_options, city_cells_of, \
    scale_cells_of
from sb3_mun.cli.evaluate_checks import check_args, held_results
from sb3_mun.common.runner import connect_ray

#: base folder of the default output folders (relative to the working directory)
EVALUATIONS_DIR = Path("evaluations")
#: shipped models the default call scores on the UD benchmark: the general policy and the
#: older policy trained on several UAV counts
BENCHMARK_DEFAULT_MODELS = ("general", "setting123_hm")


def build_parser(prog: Optional[str] = None) -> argparse.ArgumentParser:
    """The options of ``sb3-mun-evaluate``.

    :param prog: program name in messages (default: from ``sys.argv[0]``)
    """
    from sb3_mun.evaluation.benchmarks.channels import CHANNEL_N_UDS, CHANNEL_NAMES
    from sb3_mun.uds import FAMILIES, PAPER_POOL_SIZE

    p = argparse.ArgumentParser(prog=prog, description="Evaluate MA-CDQL models against placement "
                                                       "baselines (the paper's Table II).",
                                formatter_class=HelpFormatter, allow_abbrev=False)
    p.add_argument("--model", action="append", default=None, metavar="PATH",
                   help="model .zip or run folder (repeatable; a run folder stands for its "
                        "best_model.zip, else final_model.zip, else its latest checkpoint), or "
                        "a seed-sweep folder (sb3-mun-train --seeds): its finished runs, one row "
                        "each, and their mean over seeds with a 95 %% interval across seeds; "
                        "default: models/*/best_model.zip (else final_model.zip)")
    p.add_argument("--setting", default="setting1,setting2,setting3",
                   help="presets, comma separated")
    p.add_argument("--pool", default="train,test",
                   help="pools, comma separated: train, test, val (the validation pool that "
                        "training uses to pick best_model.zip)")
    p.add_argument("--ud", default=None, choices=list(FAMILIES),
                   help="UD family of the cells instead of the presets' paper_hotspots (any family of "
                        "sb3_mun.uds.registry, drawn with the preset's user count)")
    p.add_argument("--n-uavs", type=int, default=None,
                   help="UAV count instead of the presets' (the shared policy takes any count)")
    p.add_argument("--kmeans-start", action="store_true",
                   help="also start each model from the K-means placement (rows 'K-means + <model>')")
    p.add_argument("--no-symmetrize", action="store_true",
                   help="leave out the '<model> + sym' rows (greedy actions of the Q-values averaged "
                        "over the area's 8 rotations/reflections)")
    p.add_argument("--out", default=None,
                   help="output folder; one that holds a results.json is refused unless --overwrite "
                        "(default: evaluations/<first model's run folder, or 'shipped'>, or a new "
                        "numbered <...>_1, _2, ... when that one exists)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the results of an earlier evaluation: in --out, or without --out "
                        "in evaluations/<name>/ itself rather than a new numbered folder")
    p.add_argument("--n-uds", type=int, default=PAPER_POOL_SIZE,
                   help="UDs per cell: the first N of each pool's UD sequence (the sequences are "
                        "prefix-stable, so N > 75 extends the paper's 75-UD pools with more UDs "
                        "of the same generator)")
    p.add_argument("--seed", type=int, default=0, help="seed of the models' random start positions")
    p.add_argument("--mun", nargs="+", default=None, metavar="KEY=VALUE",
                   help="override the cells' physics, MUNConfig fields of "
                        "sb3_mun.evaluation.cells.PHYSICS_FIELDS (altitude, antenna, radio, channel), as "
                        "sb3-mun-train's --mun (KEY=VALUE pairs or a YAML file of them), e.g. --mun "
                        "channel=al_hourani channel_env=high_rise: the baselines are placed and the models "
                        "fly under them (Table II, the UD benchmark, the scale benchmark); results.json "
                        "records the channel in its protocol")
    p.add_argument("--rb-model", default=None, choices=["full_load", "random"],
                   help="RB model of the evaluation (default: the first model's)")
    p.add_argument("--budget-s", type=float, default=5.0,
                   help="time cap of the best-known local search per UD (s)")
    p.add_argument("--no-cache", action="store_true",
                   help="recompute the baselines (default: the committed placements of "
                        "results/baseline_placements/, then the cache in $SB3_MUN_CACHE or "
                        "~/.cache/sb3_mun)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--gif", action="store_true",
                   help="also write an animated GIF of the first model's episode on the first UD of "
                        "the first column (episode_<column>_<model>.gif)")
    p.add_argument("--benchmark", action="store_true",
                   help="also score the models on the UD benchmark (every benchmark family x 2-6 "
                        "UAVs); on by default when no --model is given (then with the shipped "
                        f"{', '.join(BENCHMARK_DEFAULT_MODELS)})")
    p.add_argument("--no-benchmark", action="store_true", help="skip the UD benchmark")
    p.add_argument("--benchmark-only", action="store_true", help="only the UD benchmark (no Table II)")
    p.add_argument("--benchmark-n-uds", type=int, default=None,
                   help=f"UDs per benchmark family (default {PAPER_POOL_SIZE}; with --channels "
                        f"{CHANNEL_N_UDS})")
    p.add_argument("--benchmark-families", default=None,
                   help="benchmark families, comma separated (default: all; see "
                        "sb3_mun.uds.registry.BENCHMARK_FAMILIES)")
    p.add_argument("--benchmark-n-uavs", default="2,3,4,5,6", help="UAV counts of the benchmark")
    p.add_argument("--benchmark-symmetrize", action="store_true",
                   help="also the general policies' '+ sym' rows on the UD benchmark (eight forward "
                        "passes per decision: about 4x the benchmark's time; the committed "
                        "results/ud_benchmark.json has them)")
    p.add_argument("--scale", action="store_true",
                   help="only the scale benchmark: benchmark families x grids from 11 x 11 (2-10 UAVs) to "
                        "51 x 51 (64 UAVs), users at 75-125 per km^2 (default model: the shipped general "
                        "policy; see sb3_mun.evaluation.benchmarks.scale)")
    p.add_argument("--scale-families", default=None,
                   help="families of the scale benchmark, comma separated (default: "
                        "sb3_mun.evaluation.benchmarks.scale.SCALE_FAMILIES)")
    p.add_argument("--scale-grids", default=None,
                   help="grids of the scale benchmark as CELLS:UAVS[+UAVS...], comma separated, e.g. "
                        "10:2+4+6,50:64 (default: 10:2+3+4+5+6+8+10,20:12,30:24,50:64)")
    p.add_argument("--scale-n-uds", type=int, default=None, help="UDs per scale-benchmark cell (default 25)")
    p.add_argument("--channels", nargs="*", default=None, metavar="NAME",
                   help="only the cross-channel benchmark: the UD benchmark (its cells from the --benchmark-* "
                        "options) under each channel NAME of sb3_mun.evaluation.benchmarks.channels.CROSS_CHANNELS "
                        f"({', '.join(CHANNEL_NAMES)}; none given: all), the baselines placed under the same "
                        "channel, plain rows (default model: the shipped general policy); writes "
                        "<out>/channels/results.json")
    p.add_argument("--cities", action="store_true",
                   help="only the city benchmark: ray-traced radio maps of four cities at 350 m and 120 m x UD "
                        "families in streets, baselines placed under them (default model: the shipped general "
                        "policy; sb3_mun.evaluation.benchmarks.cities); writes <out>/cities/")
    p.add_argument("--city-scenes", default=None, help="city scenes, comma separated (default: all)")
    p.add_argument("--city-altitudes", default=None,
                   help="UAV altitudes of the city benchmark (m), comma separated (default: 350,120, the "
                        "committed tables')")
    p.add_argument("--city-n-uds", type=int, default=None, help="UDs per city cell (default 15)")
    p.add_argument("--city-users", default="streets", choices=("streets", "anywhere"),
                   help="where the city UDs' users stand (MUNConfig.radio_map_users)")
    p.add_argument("--dynamic", action="store_true",
                   help="only the dynamic benchmark: missions of moving users (static, pedestrians, vehicles, "
                        "Gauss-Markov, drifting groups, roads) x fleets 2-6 on 11 x 11 and 12 on 21 x 21 x fleet "
                        "schedules (none, a loss, a loss and an arrival), the policy against tracking baselines "
                        "(default model: the shipped general policy; see sb3_mun.evaluation.benchmarks.dynamic)")
    p.add_argument("--dynamic-mobility", default=None,
                   help="mobility of the dynamic benchmark, comma separated (default: all of "
                        "sb3_mun.evaluation.benchmarks.dynamic.DYNAMIC_MOBILITY)")
    p.add_argument("--dynamic-missions", type=int, default=None, help="missions per dynamic cell (default 25)")
    p.add_argument("--dynamic-moves", type=int, default=None, help="moves per mission (default 45)")
    p.add_argument("--no-progress-bar", action="store_true",
                   help="no progress bar over the cells (on a terminal: a bar beside the per-cell lines)")
    p.add_argument("--n-jobs", type=int, default=2,
                   help="processes sharing the cells out (each loads the models and runs one torch "
                        "thread; the results are those of one process); 1: everything here")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="share the work out over the Ray cluster at ADDRESS instead of --n-jobs "
                        "processes: 'auto' (the cluster `ray start --head` started on this machine) or "
                        "HOST:PORT; the results are those of one process (pip install 'sb3_mun[cluster]')")
    p.add_argument("--device", default="cpu", help="torch device of the models")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: torch's choice, all cores; the '+ sym' rows "
                        "batch 8 copies of every state and use them)")
    return p


def _cache_line(cache) -> str:
    """Where the baselines came from: ``<folder> (<hits> hits, <n> of them committed, <misses> misses)``."""
    if not cache.enabled:
        return "off"
    return (f"{cache.folder} ({cache.hits} hits, {cache.committed_hits} of them committed placements, "
            f"{cache.misses} misses)")


def _fail(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2


def _run_benchmark(args: argparse.Namespace, models, cells, cache):
    """Score ``models`` on the benchmark cells: every model plain, the general policies also
    from the K-means start (and ``+ sym`` with ``--benchmark-symmetrize``); print the summary
    table."""
    from sb3_mun.config import trained_on_stream
    from sb3_mun.evaluation.loop import evaluate
    from sb3_mun.evaluation.benchmarks.ud import benchmark_summary, format_benchmark

    general = [m.name for m in models if trained_on_stream(m.run_config)]
    print(f"\nUD benchmark: {', '.join(m.name for m in models)} on {len(cells)} cells "
          f"({len(cells[0].uds)} UDs each)", flush=True)
    results, _ = evaluate(models, cells, seed=args.seed, kmeans_start=general,  # plain rows only
                          symmetrize=general if args.benchmark_symmetrize else [], cache=cache,
                          budget_s=args.budget_s, n_jobs=args.n_jobs, ray_address=args.ray, verbose=1,
                          best_response=True)
    results["summary"] = benchmark_summary(results)
    print()
    print(format_benchmark(results))
    return results


def _run_scale(args: argparse.Namespace, models, cells, cache):
    """Score ``models`` on the scale benchmark's cells (plain rows); print the table."""
    from sb3_mun.evaluation.loop import evaluate
    from sb3_mun.evaluation.benchmarks.scale import format_scale, scale_restarts, scale_summary, trained_cells

    print(f"\nscale benchmark: {', '.join(m.name for m in models)} on {len(cells)} cells", flush=True)
    # plain rows only: "+ sym" takes 8 forward passes per decision, past the decision budget
    results, _ = evaluate(models, cells, seed=args.seed, symmetrize=False, cache=cache,
                          budget_s=args.budget_s, max_restarts=scale_restarts, n_jobs=args.n_jobs,
                          ray_address=args.ray, verbose=1, best_response=True)
    trained = {m.name: trained_cells(m.run_config, cells) for m in models}
    results["summary"] = scale_summary(results, trained)
    results["summary"]["trained_columns"] = {k: sorted(v) for k, v in trained.items()}
    print()
    print(format_scale(results))
    return results


def default_out_name(models, shipped: bool, groups: Sequence[str] = ()) -> str:
    """The folder name under ``evaluations/``: ``shipped`` for the shipped set, else the first
    seed sweep's folder name, else the first model's run-folder name.

    :param models: the loaded models
    :param shipped: the default shipped set was evaluated (no ``--model``)
    :param groups: names of the seed sweeps evaluated
    """
    from sb3_mun.evaluation.reports.figures import safe_name

    if shipped:
        return "shipped"
    return safe_name(groups[0] if groups else models[0].run_dir.name)


def expand_seed_sweeps(paths: Sequence[str]) -> List[Tuple[str, Optional[str]]]:
    """Replace each seed-sweep folder of ``paths`` by its finished runs' folders.

    :param paths: ``--model`` values
    :return: ``(model path, sweep name or None)`` per model; a sweep's name is its folder's
    :raises ValueError: a sweep without a finished run, or two sweeps of the same name
    """
    from sb3_mun.experiment.seed_sweep import read_sweep, sweep_model_paths

    out: List[Tuple[str, Optional[str]]] = []
    names = set()
    for p in paths:
        if not (Path(p).is_dir() and read_sweep(p) is not None):
            out.append((p, None))
            continue
        name = Path(p).resolve().name
        if name in names:
            raise ValueError(f"two seed sweeps are named {name!r}: evaluate them separately")
        names.add(name)
        runs = [str(r) for r in sweep_model_paths(p)]
        if not runs:
            raise ValueError(f"seed sweep {p} has no finished run yet (see {Path(p) / 'sweep.json'})")
        out += [(r, name) for r in runs]
    return out


def _general_unless_given(args: argparse.Namespace, models) -> list:
    """The models a benchmark beyond Table II flies: the ``--model`` ones, else the shipped
    general policy alone (empty if there is none)."""
    return list(models) if args.model else [m for m in models if m.name == "general"]


def _output_folder(args: argparse.Namespace, models, groups, out: Optional[Path]) -> Path:
    """``--out``, else ``evaluations/<name>/`` (or a new numbered one without ``--overwrite``),
    claimed only now, so an interrupted evaluation leaves no empty folder."""
    from sb3_mun.common.files import claim_free_dir

    if out is not None:
        return out
    base = EVALUATIONS_DIR / default_out_name(models, shipped=not args.model, groups=list(groups))
    return base if args.overwrite else claim_free_dir(base)


def _scale_main(args: argparse.Namespace, prog: str, models, groups, out: Optional[Path],
                physics: Dict[str, Any]) -> int:
    """``--scale``: the scale benchmark only, into ``<out>/scale``."""
    from sb3_mun.evaluation.reports.results import write_results
    from sb3_mun.placements.cache import BaselineCache

    if args.benchmark or args.benchmark_only:
        return _fail(prog, "--scale runs the scale benchmark only: drop --benchmark / --benchmark-only")
    models = _general_unless_given(args, models)
    if not models:
        return _fail(prog, "no shipped general model in models/ for the scale benchmark: pass --model PATH")
    local = [m.name for m in models if m.cfg.observation == "local"]
    try:
        cells = scale_cells_of(args, args.rb_model or models[0].cfg.rb_model, physics)
        if len(local) != len(models):
            grids = sorted({c.cfg.grid_m for c in cells})
            if len(grids) > 1:
                raise ValueError(f"{[m.name for m in models if m.name not in local]}: a model over the whole "
                                 f"area flies one grid, the scale benchmark has {grids}; pass a model trained "
                                 "with MUNConfig(observation='local'), or --scale-grids with one grid")
    except ValueError as exc:
        return _fail(prog, str(exc))
    cache = BaselineCache(enabled=not args.no_cache)
    t0 = time.perf_counter()
    results = _run_scale(args, models, cells, cache)
    out = _output_folder(args, models, groups, out)
    written = list(write_results(results, out / "scale"))
    print(f"\nwrote {len(written)} files into {out / 'scale'}; {time.perf_counter() - t0:.1f} s, "
          f"baseline cache {_cache_line(cache)}")
    return 0


def _channels_main(args: argparse.Namespace, prog: str, models, groups, out: Optional[Path]) -> int:
    """``--channels``: the cross-channel benchmark only, into ``<out>/channels/results.json``."""
    import json

    from sb3_mun.common.files import atomic_write_text
    from sb3_mun.evaluation.benchmarks.channels import CHANNEL_N_UDS, channel_cells, channel_evaluate, cross_channels, \
        format_channels
    from sb3_mun.placements.cache import BaselineCache

    if args.benchmark or args.benchmark_only or args.scale or args.dynamic or args.mun:
        return _fail(prog, "--channels runs the cross-channel benchmark only (each channel sets its own physics): "
                           "drop --benchmark / --benchmark-only / --scale / --dynamic / --mun")
    models = _general_unless_given(args, models)
    if not models:
        return _fail(prog, "no shipped general model in models/ for the cross-channel benchmark: pass --model PATH")
    try:
        channels = cross_channels(args.channels)
        families, counts, n_uds = benchmark_options(args, CHANNEL_N_UDS)
        with flags_of(BENCHMARK_FLAGS):  # every channel's cells are these: refused here, before any compute
            channel_cells(channels[0], families, counts, n_uds, args.rb_model or models[0].cfg.rb_model)
    except ValueError as exc:
        return _fail(prog, str(exc))
    cache = BaselineCache(enabled=not args.no_cache)
    t0 = time.perf_counter()
    print(f"cross-channel benchmark: {', '.join(m.name for m in models)} under {', '.join(c.name for c in channels)}"
          f" ({len(families)} families x {len(counts)} UAV counts, {n_uds} UDs per family)", flush=True)
    try:
        results = channel_evaluate(models, channels, families, counts, n_uds,
                                   rb_model=args.rb_model or models[0].cfg.rb_model, seed=args.seed, cache=cache,
                                   budget_s=args.budget_s, n_jobs=args.n_jobs, ray_address=args.ray, verbose=1)
    except ValueError as exc:  # e.g. a family or UAV count the UD benchmark refuses
        return _fail(prog, str(exc))
    print()
    print(format_channels(results))
    out = _output_folder(args, models, groups, out)
    path = out / "channels" / "results.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(results, indent=1))
    print(f"\nwrote {path}; {time.perf_counter() - t0:.1f} s, baseline cache {_cache_line(cache)}")
    return 0


def _cities_main(args: argparse.Namespace, prog: str, models, groups, out: Optional[Path]) -> int:
    """``--cities``: the city benchmark only, into ``<out>/cities/`` (results.json, a figure per scene)."""
    from sb3_mun.evaluation.benchmarks.cities import run_cities
    from sb3_mun.placements.cache import BaselineCache

    if args.benchmark or args.benchmark_only or args.scale or args.dynamic or args.mun:
        return _fail(prog, "--cities runs the city benchmark only (each table sets its own grid, altitude and "
                           "channel): drop --benchmark / --benchmark-only / --scale / --dynamic / --mun")
    models = _general_unless_given(args, models)
    flat = [m.name for m in models if m.cfg.observation != "local"]
    if not models or flat:
        return _fail(prog, f"{flat or 'no shipped general model'}: the city benchmark flies models trained with "
                           "MUNConfig(observation='local') (default: the shipped general policy); pass --model PATH")
    try:
        cells = city_cells_of(args, args.rb_model or models[0].cfg.rb_model)
    except ValueError as exc:
        return _fail(prog, str(exc))
    cache, t0 = BaselineCache(enabled=not args.no_cache), time.perf_counter()
    run_cities(models, cells, lambda: _output_folder(args, models, groups, out) / "cities", seed=args.seed,
               symmetrize=not args.no_symmetrize, cache=cache, budget_s=args.budget_s, n_jobs=args.n_jobs,
               figures=not args.no_figures)
    print(f"{time.perf_counter() - t0:.1f} s, baseline cache {_cache_line(cache)}")
    return 0


def _dynamic_main(args: argparse.Namespace, prog: str, models, groups, out: Optional[Path]) -> int:
    """``--dynamic``: the dynamic benchmark only, into ``<out>/dynamic/results.json``."""
    import json

    from sb3_mun.common.files import atomic_write_text
    from sb3_mun.evaluation.benchmarks.dynamic import N_MISSIONS, N_MOVES, dynamic_cells, dynamic_evaluate, \
        format_dynamic, rounded

    if args.benchmark or args.benchmark_only or args.scale or args.mun:
        return _fail(prog, "--dynamic runs the dynamic benchmark only, under the paper's physics: drop --benchmark / "
                           "--benchmark-only / --scale / --mun")
    models = _general_unless_given(args, models)
    if not models:
        return _fail(prog, "no shipped general model in models/ for the dynamic benchmark: pass --model PATH")
    flat = [m.name for m in models if m.cfg.observation != "local"]
    if flat:
        return _fail(prog, f"{flat}: the dynamic benchmark's fleets change size; pass models trained with "
                           "MUNConfig(observation='local')")
    try:
        with flags_of({"mobility": "--dynamic-mobility"}):
            cells = dynamic_cells(n_missions=N_MISSIONS if args.dynamic_missions is None else args.dynamic_missions,
                                  n_moves=N_MOVES if args.dynamic_moves is None else args.dynamic_moves,
                                  mobility=csv_list(args.dynamic_mobility) if args.dynamic_mobility else None)
    except ValueError as exc:
        return _fail(prog, str(exc))
    t0 = time.perf_counter()
    print(f"dynamic benchmark: {', '.join(m.name for m in models)} on {len(cells)} cells", flush=True)
    results = dynamic_evaluate([(m.name, str(m.path)) for m in models], cells,
                               symmetrize=[] if args.no_symmetrize else [m.name for m in models],
                               n_jobs=args.n_jobs, ray_address=args.ray, verbose=1)
    print()
    print(format_dynamic(results))
    out = _output_folder(args, models, groups, out)
    path = out / "dynamic" / "results.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(rounded(results), separators=(",", ":")))
    print(f"\nwrote {path}; {time.perf_counter() - t0:.1f} s")
    if args.gif:
        from sb3_mun.evaluation.benchmarks.dynamic import mission_gif_of

        gif = mission_gif_of(str(models[0].path), path.parent / "mission.gif", name=models[0].name)
        print(f"wrote {gif}")
    return 0


def main(argv: Optional[List[str]] = None, prog: Optional[str] = None,
         models_root: Optional[Path] = None) -> int:
    """Run ``sb3-mun-evaluate``; returns the exit code (2: bad input).

    :param argv: the arguments (default: ``sys.argv[1:]``)
    :param prog: program name in messages (default: from ``sys.argv[0]``)
    :param models_root: folder of the shipped models (default: ``models/`` in the working
        directory)
    """
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    prog = parser.prog
    from sb3_mun.evaluation import loop

    loop.PROGRESS = False if args.no_progress_bar else None  # every call its own
    models_root = Path(models_root) if models_root is not None else Path("models")
    for p in args.model or []:  # before the slow imports (torch, SB3)
        if not Path(p).exists():
            return _fail(prog, f"model file {p} does not exist")
    out = Path(args.out) if args.out else None
    try:  # the one validation layer: every flag's range, the output folder, before any compute
        check_args(args)
        if out is not None:
            held = held_results(args, out)
            if held and not args.overwrite:
                raise ValueError(f"--out {out} already holds {held[0].relative_to(out).as_posix()}: pass "
                                 "--overwrite to replace it"
                                 + (f" and {len(held) - 1} more file(s) this command writes" if len(held) > 1 else "")
                                 + ", or another --out (or none: a new folder under evaluations/)")
    except ValueError as exc:
        return _fail(prog, str(exc))
    if out is not None:
        from sb3_mun.common.files import remove_stale_temp_files

        remove_stale_temp_files(out)  # what killed writes of an earlier evaluation left here
    from sb3_mun.evaluation.cells import check_physics, make_cells
    from sb3_mun.evaluation.benchmarks.channels import cross_channels
    from sb3_mun.evaluation.loading import load_models, shipped_models
    from sb3_mun.evaluation.loop import evaluate
    from sb3_mun.evaluation.reports.results import format_table, write_results
    from sb3_mun.evaluation.seed_stats import (
        benchmark_seed_stats,
        format_benchmark_seed_groups,
        format_seed_groups,
        seed_group_stats,
    )
    from sb3_mun.placements.cache import BaselineCache

    paths = args.model
    if not paths:
        paths = [str(p) for p in shipped_models(models_root)]
        if not paths:
            return _fail(prog, f"no --model given and no shipped models in {models_root} "
                               "(expected models/<name>/best_model.zip or final_model.zip); "
                               "train one with sb3-mun-train and pass --model PATH")
    if args.ray is not None:
        try:
            connect_ray(args.ray)
        except (ValueError, ConnectionError, RuntimeError) as exc:
            return _fail(prog, f"--ray {args.ray}: {exc}")
    try:  # before loading the models
        physics = check_physics(parse_params(args.mun, "--mun"))
        if args.channels:
            cross_channels(args.channels)
    except ValueError as exc:
        return _fail(prog, str(exc))
    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    try:
        entries = expand_seed_sweeps(paths)
        models = load_models([p for p, _ in entries], device=args.device)
    except (FileNotFoundError, ValueError) as exc:
        return _fail(prog, str(exc))
    groups: Dict[str, List[str]] = {}
    for m, (p, group) in zip(models, entries):  # a sweep's runs are rows <sweep>/seed_<s>
        if group is not None:
            m.name = f"{group}/{Path(p).name}"
            groups.setdefault(group, []).append(m.name)
    if args.benchmark_only and args.no_benchmark:
        return _fail(prog, "--benchmark-only and --no-benchmark contradict each other")
    if args.benchmark_symmetrize and args.no_symmetrize:
        return _fail(prog, "--benchmark-symmetrize and --no-symmetrize contradict each other")
    if args.channels is not None:
        return _channels_main(args, prog, models, groups, out)
    if args.dynamic:
        return _dynamic_main(args, prog, models, groups, out)
    if args.cities:
        return _cities_main(args, prog, models, groups, out)
    if args.scale:
        return _scale_main(args, prog, models, groups, out, physics)
    run_benchmark = not args.no_benchmark and (args.benchmark or args.benchmark_only or not args.model)
    try:
        rb_model = args.rb_model or models[0].cfg.rb_model
        with flags_of({"n_uavs": "--n-uavs", "setting": "--setting", "pool": "--pool"}):
            cells = [] if args.benchmark_only else make_cells(
                csv_list(args.setting), csv_list(args.pool), args.n_uds, ud_family=args.ud,
                n_uavs=args.n_uavs, rb_model=rb_model, physics=physics)
        bench_cells = benchmark_cells_of(args, rb_model, physics) if run_benchmark else []
    except ValueError as exc:
        return _fail(prog, str(exc))
    bench_models = models
    if bench_cells and not args.model:
        bench_models = [m for m in models if m.name in BENCHMARK_DEFAULT_MODELS]
        if not bench_models:
            return _fail(prog, f"no shipped {' or '.join(BENCHMARK_DEFAULT_MODELS)} model in {models_root} "
                               "for the UD benchmark: pass --no-benchmark, or --model PATH --benchmark")
    cache = BaselineCache(enabled=not args.no_cache)
    t0 = time.perf_counter()
    if cells:
        print(f"evaluating {', '.join(m.name for m in models)} on "
              f"{', '.join(c.column for c in cells)} ({args.n_uds} UDs each)", flush=True)
        results, run = evaluate(models, cells, seed=args.seed, kmeans_start=args.kmeans_start,
                                symmetrize=not args.no_symmetrize, cache=cache, budget_s=args.budget_s,
                                n_jobs=args.n_jobs, ray_address=args.ray, verbose=1)
        print()
        print(format_table(results))
        if groups:
            results["seed_groups"] = seed_group_stats(results, groups)
            print()
            print(format_seed_groups(results["seed_groups"], list(results["columns"])))
    if bench_cells:
        bench_results = _run_benchmark(args, bench_models, bench_cells, cache)
        if groups:
            bench_results["seed_groups"] = seed_group_stats(bench_results, groups)
            bench_results["summary"]["seed_groups"] = benchmark_seed_stats(bench_results["summary"], groups)
            print()
            print(format_benchmark_seed_groups(bench_results["summary"]["seed_groups"]))
    out = _output_folder(args, models, groups, out)
    written: List[Path] = []
    if bench_cells:
        written += list(write_results(bench_results, out / "benchmark"))
    if not cells:
        print(f"\nwrote {len(written)} files into {out / 'benchmark'}; {time.perf_counter() - t0:.1f} s, "
              f"baseline cache {_cache_line(cache)}")
        return 0
    written = list(write_results(results, out)) + written
    if not args.no_figures:
        from sb3_mun.evaluation.reports.figures import evaluation_figures

        written += evaluation_figures(run, models, out, n_jobs=args.n_jobs)
    if args.gif:
        from sb3_mun.evaluation.reports.figures import evaluation_gif

        written.append(evaluation_gif(run, models, out))
    print(f"\nwrote {len(written)} files into {out} (results.json, results.csv"
          f"{', figures' if not args.no_figures else ''}{', GIF' if args.gif else ''}"
          f"{', benchmark/results.json' if bench_cells else ''}); "
          f"{time.perf_counter() - t0:.1f} s, "
          f"baseline cache {_cache_line(cache)}")
    return 0

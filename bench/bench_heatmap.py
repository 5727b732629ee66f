"""Speed of ``sb3_mun.core.heatmap.ud_heatmap`` against the literal-loop Algorithm 1.

For ``n`` x ``n`` pixels (default 101), ``--users`` users (default 100, the first UD of the
setting-1 train pool, or uniform users with ``--uniform``) and ``--iterations`` broadening
passes (default 3), with the config defaults ``coh_r_m`` and ``broad_r``: checks that the
package's heatmap equals the literal version of ``sb3_mun/testing/literal_model.py`` (``H0`` by looping
every pixel and user, then Jacobi passes of the clipped box mean by explicit loops) with
``np.allclose`` (and that ``H0`` matches exactly), and that ``density_map`` (downsampled,
scaled ``H2``) equals its loop version; then prints both times (best of ``--repeats`` for the
package, of ``--ref-repeats`` for the reference) and the ratio. Target: >= 100x.

Run: ``python bench/bench_heatmap.py`` (about 10 s, one core).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sb3_mun.config import MUNConfig  # noqa: E402
from sb3_mun.core.heatmap import cohesion_counts, density_map, ud_heatmap  # noqa: E402
from sb3_mun.testing.literal_model import literal_density_map, literal_heatmap  # noqa: E402
from sb3_mun.uds import make_pool  # noqa: E402

TARGET_RATIO = 100.0


def main(argv=None) -> int:
    cfg0 = MUNConfig()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=101, help="pixels per side")
    ap.add_argument("--users", type=int, default=100)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--coh-r", type=float, default=cfg0.coh_r_m, help="cohesion radius (m)")
    ap.add_argument("--broad-r", type=int, default=cfg0.broad_r, help="broadening radius (pixels)")
    ap.add_argument("--uniform", action="store_true", help="uniform users instead of a setting-1 UD")
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--ref-repeats", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass

    side = cfg0.side_m
    if args.uniform or args.users != cfg0.n_users:
        users = np.random.default_rng(0).uniform(0, side, size=(args.users, 2))
        source = f"{args.users} uniform users"
    else:
        users = make_pool(cfg0, 1, seed=0, split="train")[0]
        source = "setting-1 train UD 0 (100 users)"
    users_l = users.tolist()
    n, coh, br, it = args.n, args.coh_r, args.broad_r, args.iterations

    ud_heatmap(users, side, n, coh, br, it)  # numba cache load / JIT
    ours_times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        h = ud_heatmap(users, side, n, coh, br, it)
        ours_times.append(time.perf_counter() - t0)
    ref_times = []
    for _ in range(args.ref_repeats):
        t0 = time.perf_counter()
        h_ref = literal_heatmap(users_l, side, n, coh, br, it)
        ref_times.append(time.perf_counter() - t0)
    h_ref = np.array(h_ref)
    h0_ok = np.array_equal(cohesion_counts(users, side, n, coh), np.array(literal_heatmap(users_l, side, n, coh, br, 0)))
    ok = np.allclose(h, h_ref, rtol=1e-12, atol=1e-12)
    max_err = float(np.max(np.abs(h - h_ref)))

    dens_ok = None
    if n == cfg0.heatmap_n and (coh, br, it) == (cfg0.coh_r_m, cfg0.broad_r, cfg0.heatmap_iters):
        dens_ok = bool(np.allclose(density_map(users, cfg0), np.array(literal_density_map(users_l, cfg0)),
                                   rtol=1e-12, atol=1e-12))

    ours, ref = min(ours_times), min(ref_times)
    ratio = ref / ours
    print(f"bench_heatmap: n={n}, {source}, coh_r_m={coh}, broad_r={br}, iterations={it}, one core")
    print(f"H0 identical: {h0_ok};  heatmap np.allclose: {ok} (max |diff| {max_err:.2e})"
          + ("" if dens_ok is None else f";  density_map (H2) np.allclose: {dens_ok}"))
    print()
    print(f"{'implementation':28} {'best':>12} {'median':>12}")
    print(f"{'ud_heatmap (package)':28} {ours * 1e3:9.3f} ms {statistics.median(ours_times) * 1e3:9.3f} ms")
    print(f"{'literal loops (reference)':28} {ref * 1e3:9.1f} ms {statistics.median(ref_times) * 1e3:9.1f} ms")
    print(f"ratio reference/package: {ratio:.0f}x  (target >= {TARGET_RATIO:.0f}x: "
          f"{'ok' if ratio >= TARGET_RATIO else 'MISS'})")
    if args.json is not None:
        args.json.write_text(json.dumps(dict(n=n, users=args.users, iterations=it, coh_r_m=coh, broad_r=br,
                                             ours_s=ours, ref_s=ref, ratio=ratio, allclose=bool(ok),
                                             h0_identical=bool(h0_ok), density_allclose=dens_ok), indent=2))
    return 0 if (ok and h0_ok and dens_ok is not False) else 1


if __name__ == "__main__":
    sys.exit(main())

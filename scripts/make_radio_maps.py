"""Ray-trace the committed radio-map tables with Sionna RT (``pip install -e .[raytracing]``,
LLVM 19: docs/model.md): every scene of ``--scenes`` at every altitude of ``--altitudes``, into
``sb3_mun/core/radio_maps/<scene>_<altitude>m.npz``.

    nice -n 10 python scripts/make_radio_maps.py
    python scripts/make_radio_maps.py --scenes munich --altitudes 350
"""

from __future__ import annotations

import argparse
import sys

from sb3_mun.core.radio_map import load
from sb3_mun.raytracing.tables import ALTITUDES_M, SCENES, make_table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    parser.add_argument("--altitudes", nargs="+", type=float, default=list(ALTITUDES_M))
    args = parser.parse_args(argv)
    for scene in args.scenes:
        for altitude in args.altitudes:
            path = make_table(scene, altitude)
            meta = load(path).meta
            print(f"{path.name}: {meta['grid_cells']} cells of {meta['cell_m']:g} m, solve {meta['solve_s']} s, "
                  f"total {meta['total_s']} s, streets {100 * meta['street_share']:.1f} %, "
                  f"{path.stat().st_size / 1e3:.0f} kB", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

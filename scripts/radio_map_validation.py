"""The committed radio maps against the formulas: line-of-sight share by elevation against
Al-Hourani's curve, excess loss over free space by elevation
(:mod:`sb3_mun.evaluation.benchmarks.radio_maps`).

    python scripts/radio_map_validation.py     # results/radio_map_validation.json, docs/radio_map_validation.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sb3_mun.common.files import atomic_write_text
from sb3_mun.evaluation.benchmarks.radio_maps import validation, validation_figure

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=ROOT / "results" / "radio_map_validation.json")
    p.add_argument("--figure", type=Path, default=ROOT / "docs" / "radio_map_validation.png")
    args = p.parse_args(argv)
    data = validation()
    atomic_write_text(args.out, json.dumps(data, indent=1))
    validation_figure(data, args.figure)
    for name, t in data["tables"].items():
        s, i = t["streets"], t["footprints"]
        print(f"{name}: streets LoS {100 * s['los_share']:.1f} %, excess median {s['excess_median_db']:+.1f} dB, "
              f"fit a={s['fit']['a']:.2f} b={s['fit']['b']:.3f} (nearest {s['fit']['nearest_env']}); "
              f"footprints LoS {100 * i['los_share']:.1f} %, excess median {i['excess_median_db']:+.1f} dB")
    print(f"wrote {args.out} and {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Write databases/cluster-catalogue.csv: 56 rigid underwing stores for the Goland wing's
four pylon stations (databases/cluster-1e7.toml), the catalogue of the 10^7-loading
cluster run (configs/cluster-1e7.toml, docs/cluster.md).

    .venv/bin/python scripts/make_cluster_catalogue.py

Deterministic (seeded): rerunning it gives the same file.  The wing weighs about 218 kg
(35.7 kg/m over 6.1 m, Goland 1945); each store is 4-40 kg, a slender body 0.6-1.6 m
long hung 0.10-0.25 m below the elastic axis, its CG 0.30 m ahead to 0.15 m behind it,
rigidly attached (no pylon springs: a rigid store adds no coordinates to the coupled
problem, Eq. 18).  Stores ahead of the elastic axis raise the flutter speed, stores
behind it lower it.
"""

import csv
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "databases" / "cluster-catalogue.csv"


def main() -> None:
    rng = np.random.default_rng(1945)
    rows = []
    for i in range(56):
        m = float(rng.uniform(4.0, 40.0))
        L = float(rng.uniform(0.6, 1.6))
        d = float(rng.uniform(0.08, 0.25))
        iyy = m * (L * L / 12 + d * d / 16)  # kg m^2, a solid cylinder about its CG
        ixx = m * d * d / 8
        rows.append(
            {
                "name": f"store-{i:02d}",
                "family": f"store-{i // 4:02d}",
                "kind": "pylon",
                "description": f"cluster-run store {i}: rigid body on a rigid pylon",
                "mass_kg": round(m, 3),
                "cg_x_m": round(float(rng.uniform(-0.30, 0.15)), 3),
                "cg_y_m": 0.0,
                "cg_z_m": round(-float(rng.uniform(0.10, 0.25)), 3),
                "ixx_kgm2": round(ixx, 4),
                "iyy_kgm2": round(iyy, 4),
                "izz_kgm2": round(iyy, 4),
            }
        )
    with open(OUT, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {OUT} ({len(rows)} stores)")


if __name__ == "__main__":
    main()

"""``dolfinx-meshfree study dam-modes``: El Infiernillo linear eigenfrequencies, per unit reading.

Table 4.1 gives the Hujeux moduli K_i, G_i as bare numbers; read as MPa the dam's first
frequency is far below the 1.3 Hz recorded at the crest (thesis §4.4; docs/hujeux.md §8).
This study decides the unit with a linear modal analysis of the section (rigid base, zone
moduli = unit * Table 4.1 values at p' = p_ref, densities from
``data/infiernillo_materials.toml``) for FEM and meshfree spaces, and writes
``dam_modes.csv``, ``dam_modes.json`` and ``dam_modes.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import time
import tomllib
from importlib import resources
from pathlib import Path

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.io.output import write_rows

__all__ = ["main", "zone_stand_ins"]


def zone_stand_ins(stiffness_unit: float) -> dict:
    """Elastic stand-ins per zone: E, nu from K = unit * K_i, G = unit * G_i; density."""
    from dolfinx_meshfree.solvers.modal import ElasticZone

    path = resources.files("dolfinx_meshfree") / "data" / "infiernillo_materials.toml"
    data = tomllib.loads(path.read_text())
    zones = {}
    for name, z in data["zones"].items():
        K, G = stiffness_unit * z["table41_K_i"], stiffness_unit * z["table41_G_i"]
        zones[name] = ElasticZone(9 * K * G / (3 * K + G), (3 * K - 2 * G) / (2 * (3 * K + G)),
                                  z["density"])
    return zones


def main(argv: list[str]) -> int:
    """Run the modal study; print the frequency table."""
    ap = argparse.ArgumentParser(prog="dolfinx-meshfree study dam-modes", description=__doc__)
    ap.add_argument("--methods", default="fem-q1,fem-q2,rkpm,efgm,rpim")
    ap.add_argument("--units", default="1e6,1e7,1e8", help="candidate stiffness units [Pa]")
    ap.add_argument(
        "--levels", default="0", help="mesh levels (0 = thesis-like default, 1 = finer)"
    )
    ap.add_argument("--modes", type=int, default=4)
    ap.add_argument("--mass", default="consistent",
                    choices=("consistent", "lumped", "lumped-hrz"),
                    help="mass matrix (lumped: row sum, HRZ for fem-q2; lumped-hrz: HRZ)")
    ap.add_argument("--out", type=Path, default=Path("results/dam-modes"))
    a = ap.parse_args(argv)
    from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

    check_study_folder(a.out)  # before any computation
    from dolfinx_meshfree.meshing import build
    from dolfinx_meshfree.meshing.infiernillo import infiernillo, level_mesh_size
    from dolfinx_meshfree.solvers.modal import natural_frequencies
    from dolfinx_meshfree.spaces import all_methods, make_space

    methods = [m for m in a.methods.split(",") if m]
    bad = [m for m in methods if m not in all_methods() or m.startswith("fem-p")]
    if bad:
        raise InputError(f"--methods {','.join(bad)}: use fem-q1, fem-q2 or meshfree methods "
                         "(the dam mesh is quadrilateral)")
    try:
        units = [float(u) for u in a.units.split(",")]
        levels = [int(v) for v in a.levels.split(",")]
    except ValueError as exc:
        raise InputError(f"--units/--levels: {exc}") from exc
    rows = []
    for level in levels:
        tm = build(infiernillo, cell="quadrilateral", mesh_size=level_mesh_size(level))
        nodes = tm.mesh.geometry.x.shape[0]
        for unit in units:
            zones = zone_stand_ins(unit)
            for m in methods:
                t0 = time.perf_counter()
                qdeg = 2 if m == "fem-q1" else 4
                f = natural_frequencies(tm, make_space(m, tm.mesh), zones, [("base", (0, 1))],
                                        n_modes=a.modes, quad_degree=qdeg,
                                        mass=a.mass).frequencies
                rows.append({"level": level, "nodes": nodes, "unit_Pa": unit, "method": m,
                             "mass": a.mass,
                             **{f"f{k + 1}_Hz": float(v) for k, v in enumerate(f)},
                             "time_s": time.perf_counter() - t0})
                print(f"level {level} ({nodes} nodes) unit {unit:8.2e} Pa {m:7s} "
                      + " ".join(f"{v:6.3f}" for v in f) + " Hz")
    with study_outputs(a.out) as out:  # all-or-nothing (io/targets.py)
        write_rows(out / "dam_modes", rows)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for m in methods:
            sel = [r for r in rows if r["method"] == m and r["level"] == levels[0]]
            ax.loglog([r["unit_Pa"] for r in sel], [r["f1_Hz"] for r in sel], "o-", label=m)
        ax.axhline(1.3, color="k", ls="--", label="recorded crest peak 1.3 Hz")
        ax.set(xlabel="Table 4.1 stiffness unit [Pa]", ylabel="first frequency [Hz]",
               title="El Infiernillo: f1 against the unit reading")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "dam_modes.png", dpi=120)
    plt.close(fig)
    print(f"wrote {a.out}/dam_modes.csv, dam_modes.json, dam_modes.png")
    return 0

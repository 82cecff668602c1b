# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # Main demo: the Kirsch plate, FEM reference and meshfree methods side by side
#
# This demo illustrates how to:
# - run a scene through the Python API (the same call as `dolfinx-meshfree run`),
# - write the FEM reference displacement to XDMF (ParaView) and a PNG of the deformed plate,
# - chart accuracy against mesh size and against wall time for FEM and meshfree methods.
#
# The scene is the infinite plate with a hole of radius $a = 1$ under $T_x = 1$ Pa
# (quarter model $[0, 5]^2$, plane strain, $E = 1000$ Pa, $\nu = 0.3$), thesis §2.3.3; errors
# are relative $L^2$ norms in percent against the Kirsch solution (2.30)-(2.31).
# Until the El Infiernillo dam scene is complete, this is the project's main job.

# +
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from dolfinx_meshfree.scenes import run_scene

out = Path(sys.argv[1] if len(sys.argv) > 1 else "results")
out.mkdir(parents=True, exist_ok=True)
# said first and flushed: a log file or pipe (not a terminal) shows it before the runs
print(f"plate-with-a-hole demo: results and charts go to {(out / 'plate-hole').resolve()}",
      flush=True)
# -

# ## FEM reference (P2) with ParaView output

ref = run_scene("plate-hole", "fem-p2", {"mesh_size": "0.25"}, out / "plate-hole")
(out / "plate-hole" / "fem-p2.json").write_text(json.dumps(ref, indent=2))
print(f"fem-p2: e_u = {ref['errors']['e_u']:.4f} %, e_energy = {ref['errors']['e_energy']:.4f} %")

# ## Accuracy against mesh size and wall time
#
# Meshfree nodes are the mesh vertices; Dirichlet symmetry conditions are imposed by Nitsche
# for the non-interpolating methods (EFGM, RKPM) and strongly for FEM and RPIM.

# +
methods = ["fem-p1", "fem-p2", "efgm", "rkpm", "rpim"]
sizes = [1.0, 0.5, 0.25]
rows = []
for method in methods:
    for h in sizes:
        r = run_scene("plate-hole", method, {"mesh_size": str(h)}, None)
        rows.append((method, h, r["dofs"], r["errors"]["e_u"], r["errors"]["e_energy"],
                     r["timings"]["total"]))
        print(f"{method:7s} h={h:5.2f} dofs={r['dofs']:6d} e_u={rows[-1][3]:.4f}% "
              f"e_energy={rows[-1][4]:.4f}% t={rows[-1][5]:.2f}s")
with open(out / "plate-hole" / "convergence.csv", "w") as f:
    f.write("method,mesh_size,dofs,e_u,e_energy,time_s\n")
    f.writelines(",".join(map(str, row)) + "\n" for row in rows)

fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for method in methods:
    sel = [r for r in rows if r[0] == method]
    axes[0].loglog([r[2] for r in sel], [r[3] for r in sel], "o-", label=method)
    axes[1].loglog([r[5] for r in sel], [r[4] for r in sel], "o-", label=method)
axes[0].set(xlabel="DOFs", ylabel="e_u [%]", title="L2 error against DOFs")
axes[1].set(xlabel="wall time [s]", ylabel="e_energy [%]", title="energy error against cost")
for ax in axes:
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
fig.tight_layout()
fig.savefig(out / "plate-hole" / "convergence.png", dpi=120)
# -

print(f"results in {out / 'plate-hole'}: plate-hole_fem-p2.xdmf (ParaView), "
      "plate-hole_fem-p2.png, convergence.png, convergence.csv, fem-p2.json")

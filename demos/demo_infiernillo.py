# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # The El Infiernillo dam under the 14 March 1979 earthquake (thesis §4.4)
#
# This demo illustrates how to:
# - mesh the zoned 145 m maximum section of the dam (gmsh: core, filter, transition, rockfill;
#   monitoring points CC at the crest and DM downstream),
# - build an approximation space (FEM or meshfree) and its operators at the quadrature points,
# - build the initial state by a staged drained gravity construction in lifts and start the
#   Hujeux internal variables from those stresses,
# - shake the dam at its base with the (synthetic stand-in of the) INCM record through the u-p
#   driver: finite strain, hypoelastic, Newmark average acceleration,
# - write the thesis's outputs: crest settlement and DM horizontal displacement histories,
#   crest and base accelerations, 5 %-damped response spectra and the crest peak frequency
#   (Table 4.3 form), the final displacement field (PNG arrows, XDMF) and a CPU-time table
#   (Table 4.2 form).
#
# Each step below is one stage of the scene (`dolfinx_meshfree.scenes.infiernillo`), so the
# numbers printed are those of `dolfinx-meshfree run infiernillo --method fem-q1 --set ...`.
# The default is the thesis's run with FEM Q1: the full 20 s record, 1000 steps (about two to
# three minutes on two cores; the first run also compiles the numba kernels); the four
# methods side by side are
#
#     python demos/demo_infiernillo.py results --methods fem-q1,rkpm,efgm,rpim
#
# (docs/infiernillo.md has the measured times and results; `--duration 3` for a quick look).
#
# **What is solved** (defaults: ``drainage=drained``, ``base=rigid``). Plane strain on the
# reference section $\Omega_0$, displacement $u$ relative to the rigid base, total Lagrangian,
# drained single phase (thesis §4.4):
#
# $$ \int_{\Omega_0} \rho\,(\ddot u + a_b(t) - g)\cdot\hat u + P' : \nabla_0 \hat u = 0,
#    \qquad u = 0 \text{ on the base}, $$
#
# with $a_b(t)$ the base acceleration (the record, horizontal and/or vertical; the thesis put
# the same INCM record on both), $P' = J\sigma' F^{-T}$ from the incremental hypoelastic
# update of the chosen rate (`rate=jaumann` by default, the thesis's (3.53)-(3.55): the dam's
# rotations are small, so the pre-stress amplification of the explicit Jaumann rotation under
# large rotation, `physics/stress_update.py`, does not arise; `rate=hughes-winget` is the mid-step,
# second-order, exactly rotating alternative, docs/infiernillo.md compares them) and the zone's
# law (`law=hujeux`: Table 4.1 per zone; `law=elastic`: the
# linear stand-ins of the modal study).
#
# **Other assumptions** (docs/infiernillo.md): the synthetic INCM stand-in of `seismic.py`
# unless `record=<path>` is given (`record_scale` scales it, 0: no input), Rayleigh damping of
# 2 % at 2 and 6 Hz (`rayleigh=0,0` for none, the thesis's unstated choice: without it the
# crest node rattles).

# +
import argparse
import dataclasses
import time
from pathlib import Path

from dolfinx_meshfree.io.output import write_json_atomic
from dolfinx_meshfree.meshfree import MeshfreeSettings
from dolfinx_meshfree.scenes import infiernillo as S

ap = argparse.ArgumentParser(description="El Infiernillo dam demo")
ap.add_argument("out", nargs="?", default="results", type=Path)
ap.add_argument("--duration", default=20.0, type=float, help="seconds of shaking (thesis: 20)")
ap.add_argument("--methods", default="fem-q1", help="comma list: fem-q1,rkpm,efgm,rpim")
ap.add_argument("--law", default="hujeux", choices=["hujeux", "elastic"])
args = ap.parse_args()
out = args.out / "infiernillo"
out.mkdir(parents=True, exist_ok=True)
# said first and flushed: a log file or pipe (not a terminal) shows it before the long run
print(f"El Infiernillo demo: results and charts go to {out.resolve()}", flush=True)
methods = args.methods.split(",")
# -

# ## Parameters and mesh
#
# The scene's `Parameters` are its `--set` keys (SI units). The mesh is the 145 m maximum
# section, 379 nodes / 331 quadrilaterals at level 0, with the four zones and the base,
# upstream face, crest and downstream face as physical groups.
#
# **Stiffness unit.** Table 4.1's K_i, G_i are read in units of 100 MPa
# (`stiffness_unit=1e8`): `dolfinx-meshfree study dam-modes` gives a first frequency of the
# section of 0.209 Hz for 1 MPa, 0.66 Hz for 10 MPa and 2.09 Hz for 100 MPa (FEM Q1/Q2, RKPM,
# EFGM, RPIM within 1 %, same on the finer level), against 2.1-3.5 Hz computed in the thesis
# and 1.3 Hz recorded at the crest.

# +
p = S.Parameters(duration=args.duration, law=args.law, methods=tuple(methods))
p.check()
settings = dataclasses.replace(MeshfreeSettings(), **S.MESHFREE_DEFAULTS)
tm = S.mesh(p)
tm.require(S.REQUIRED_GROUPS)
print(f"mesh: {tm.mesh.geometry.x.shape[0]} nodes, "
      f"{tm.mesh.topology.index_map(2).size_local} cells")
# -

# ## One run per method
#
# **Spaces.** `discretise` builds the displacement space of the method on the mesh nodes (FEM
# Q1/Q2, or a meshfree family with the thesis's modified quartic weights, §4.4.2.3; RPIM:
# Wendland C2), the 3x3 Gauss points of each cell (2x2 for Q1), the operators Phi, dPhi at
# those points (built once: total Lagrangian) and the zone of each point.
#
# **Construction** (the GEFDYN construction run of the thesis is not available). `construct`
# places the dam in `lifts` horizontal layers by a soft-element activation scheme on the fixed
# mesh: at lift k the cells of layers <= k are active, the others keep a stiffness `soft`
# times smaller and no weight; the weight of layer k is applied and one linear drained solve
# gives the increment, with the tangent of Hujeux's nonlinear elasticity
# K = K_i (p/p_ref)^n, G = G_i (p/p_ref)^n at the current stress (|p| floored at `p_floor`).
# The increments are summed at every point, so the result is in discrete equilibrium with the
# full weight to round-off (`construction_residual`). Displacements are reset to zero after
# construction: the dynamic run's Omega_0 is the built dam.
#
# **Start of the law.** `start_law` gives points in tension (near the crest) the linear
# elastic rockfill stand-in (zone `tension-cap`) and starts the Hujeux zones
# over-consolidated at the construction stress (`Hujeux.consolidated_state`, docs/hujeux.md):
# p_c per point is the smallest |p_c| >= |p_c0| that keeps every mechanism inside, so that a
# zero strain increment changes no stress (`initial_return` = 0).
#
# **Densities.** Per zone (``data/infiernillo_materials.toml``: saturated bulk densities,
# 2000-2050 kg/m^3, an assumption stated in docs/infiernillo.md): the driver takes rho per
# quadrature point, in the construction weight, the mass matrix and the base-acceleration load;
# the area-weighted mean (2004 kg/m^3) is reported as ``density``.
#
# **Record and time loop.** `seismic_problem` puts the rigid base (u = 0, the record as the
# base acceleration a_b(t)) or the compliant one into the u-p driver's model; `monitors`
# records U and A at CC and DM every step; `shake` runs the Newmark average-acceleration loop
# with full Newton and a backtracking line search.

# +
runs = []
for method in methods:
    cpu0, wall0 = time.process_time(), time.perf_counter()
    d = S.discretise(p, method, S.method_settings(settings, method, method), tm)
    laws = S.zone_laws(p)
    sigma0, info = S.construct(p, tm, d.space, d.quad, d.op, laws, d.zq, d.rho, d.p0_q)
    law, law_state0, info_start = S.start_law(p, laws, d.zq, sigma0)
    info.update(info_start)
    print(f"{method}: {d.space.n} nodes, {d.quad.size} points; construction residual "
          f"{info['construction_residual']:.1e} of the weight, "
          f"{info.get('tension_points', 0)} Hujeux points in tension")
    problem = S.seismic_problem(p, d, sigma0, law, law_state0, info)
    record, nodes = S.monitors(p, d, problem, info)
    state, times, records, iterations = S.shake(p, method, problem, record, problem.start,
                                                [], [], None, sigma0, info)
    hist = S.histories(p, problem, times, records)
    timings = {"total": time.perf_counter() - wall0}
    runs.append(S.method_result(p, method, d, state, hist, info, nodes, sigma0, iterations,
                                time.process_time() - cpu0, timings))
# -

# ## Outputs
#
# Histories and spectra (CSV, PNG), the final displacement field (PNG arrows: the failure
# mechanism; XDMF for ParaView) and the Tables 4.2 / 4.3 forms, written by the scene's own
# `write_outputs`.

# +
S.write_outputs(out, runs, p)
for r in runs:
    S.save_final_state(out, r)
write_json_atomic(out / "infiernillo.json", {r["method"]: r["metrics"] for r in runs})
m = runs[0]["metrics"]
print(f"crest settlement {100 * m['crest_settlement']:.2f} cm (positive down), "
      f"DM horizontal {100 * m['dm_horizontal']:.2f} cm (positive downstream)")
print(f"crest peak frequency {m['crest_peak_frequency']:.2f} Hz (thesis FEM 3.5, recorded 1.3), "
      f"crest PGA {m['crest_pga']:.3f} g (base {m['base_pga']:.3f} g)")
print(f"CPU time {m['cpu_time']:.1f} s, {m['steps']} steps (thesis Table 4.2: 25,670-32,718 s "
      "for 1000 steps)")
print((out / "cpu_times.md").read_text())
print((out / "table43.md").read_text())
print(f"charts in {out}: spectra.png, histories_<method>.png, displacement_<method>.png "
      "(arrows: the failure mechanism), displacement_<method>.xdmf (ParaView), "
      "histories_<method>.csv, spectra_<method>.csv, cpu_times.md, table43.md, infiernillo.json")
# -

# ## Beyond the thesis: pore water and a compliant base
#
# The same stages run the coupled and compliant variants (`--set drainage=coupled`,
# `--set base=compliant` on the command line; docs/infiernillo.md has the measurements).
#
# assumption): the u-p model (3.115), (3.117) with, per zone, k/mu = k_h / (rho_w g) from the
# toml's hydraulic conductivities k_h [m/s] (times ``permeability_factor``), the porosity n0 and
# water compressibility ``fluid_compressibility`` beta_w [1/Pa] (4.5e-10). Pressure space:
# ``fem-q1`` -> Q1/Q1 with the projection stabilisation (the recommended pair), ``fem-q2`` ->
# Taylor-Hood Q2/Q1 (measured: with Hujeux its crest rattles, docs/infiernillo.md), meshfree ->
# the same space for p with the projection stabilisation. Initial pore pressure:
# hydrostatic below a phreatic surface, p0 = rho_w g max(h(x) - y, 0), h = the reservoir level
# upstream of the core, a straight drop across the core to its downstream toe, none downstream
# (:func:`phreatic_level`); ``reservoir=false``: p0 = 0 (no water, the saturated model at zero
# pore pressure). Drained boundaries p = p0 on the upstream face, the crest and the downstream
# face; the base is impermeable. Darcy's fluid-weight term is kept below the phreatic surface
# and dropped above it (:func:`hydraulic_fields`): p0 is then a steady state and p - p0 the
# excess pore pressure. The construction is in effective stress: the lifts are drained (p = 0)
# and a last stage applies the reservoir traction and int p0 div w (buoyancy and seepage
# forces), so sigma' - p0 1 is in discrete equilibrium with the weight and the water; Hujeux
# points the consistent start cannot hold (beyond failure under that stage: the upstream core,
# full reservoir) keep the elastic stand-in like the tension points (``inadmissible_points``).
#
# **base=compliant** (beyond the thesis): the rigid base becomes Lysmer-Kuhlemeyer dashpots of
#
# record enters as the traction 2 rho c v_inc(t) of an incident wave (horizontal: S wave with
# c_s, vertical: P wave with c_p), the unknowns are total displacements and no base
# acceleration acts on the mass. Convention: the INCM record is an **outcrop** motion (the
# thesis treats it as outcropping rock), twice the incident wave: v_inc = (1/2) int a dt, i.e.
# a traction rho c v_out; a within motion would need deconvolution and is not offered
# (use base=rigid). The static base reaction of the (fixed-base) construction is applied as
# the constant ``Model.nodal_loads``, so the dam does not sink at t = 0. What holds the rigid-
# body modes: the dashpots alone. No foundation block is meshed: the foundation is the
# half-space the dashpots stand for (1-D impedance per unit area, exact for vertically
# incident plane waves). With the static reaction balanced exactly there is no net constant
# force on the dam, so its rigid modes have no static load to drift under; dynamically the
# dashpots tie them to the input within m / (rho_r c B) = 0.03 s (horizontal: the dam's mass
# over the base dashpot), so the dam follows the outcrop displacement (baseline-corrected
# record: back to zero) plus its deformation (measured: the base nodes end the 20 s Hujeux run
# 0.5 cm from it, the elastic one 2e-5 m); the Rayleigh term alpha M acts on the total
# velocity, a further drag on rigid motion (2-3 % of the inertia of the ground motion). The
# reported displacements (``crest_settlement``, ``dm_horizontal``) are relative to the mean
# displacement of the base nodes; ``*_total`` are the absolute ones.
#

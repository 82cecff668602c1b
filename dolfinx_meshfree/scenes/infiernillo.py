# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

# # El Infiernillo dam under the 14 March 1979 earthquake (thesis §4.4)
#
# This scene illustrates how to:
# - build the zoned maximum section of the dam (gmsh, four material zones, CC and DM points),
# - build the initial state by a staged, drained gravity construction in lifts and start the
#   Hujeux internal variables from those stresses (hujeux-law.md §6),
# - run the seismic response (finite strain, hypoelastic, drained or coupled u-p, rigid or
#   compliant base, Newmark average acceleration) with FEM or a meshfree space through the one
#   u-p driver, with per-zone densities (and permeabilities when coupled),
# - write the thesis's outputs: crest settlement / DM horizontal displacement histories,
#   crest and base accelerations, 5 %-damped response spectra and the crest peak frequency
#   (Table 4.3 form), the final displacement field (arrows, PNG; XDMF) and a CPU-time table
#   (Table 4.2 form), with checkpoint / restart.
#
# **What is solved** (defaults: ``drainage=drained``, ``base=rigid``). Plane strain on the
# reference section $\Omega_0$, displacement $u$ relative to the rigid base, total Lagrangian,
# drained single phase (thesis L11333-11338):
#
# $$ \int_{\Omega_0} \rho\,(\ddot u + a_b(t) - g)\cdot\hat u + P' : \nabla_0 \hat u = 0,
#    \qquad u = 0 \text{ on the base}, $$
#
# with $a_b(t)$ the base acceleration (the record, horizontal and/or vertical; the thesis put
# the same INCM record on both), $P' = J\sigma' F^{-T}$ from the incremental hypoelastic
# update of the chosen rate (`rate=jaumann` by default, the thesis's (3.53)-(3.55): the dam's
# rotations are small, so the pre-stress amplification of the explicit Jaumann rotation under
# large rotation, stress_update.py, does not arise; `rate=hughes-winget` is the mid-step,
# second-order, exactly rotating alternative, docs/infiernillo.md compares them) and the zone's
# law (`law=hujeux`: Table 4.1 per zone; `law=elastic`: the
# linear stand-ins of the modal study).
#
# **Stiffness unit.** Table 4.1's K_i, G_i are read in units of 100 MPa
# (`stiffness_unit=1e8`): `dolfinx-meshfree study dam-modes` gives a first frequency of the
# section of 0.209 Hz for 1 MPa, 0.66 Hz for 10 MPa and 2.09 Hz for 100 MPa (FEM Q1/Q2, RKPM,
# EFGM, RPIM within 1 %, same on the finer level), against 2.1-3.5 Hz computed in the thesis
# and 1.3 Hz recorded at the crest.
#
# **Initial state (the GEFDYN construction run is not available).** Sequential lifts by a
# soft-element activation scheme on the fixed mesh: the section is cut into `lifts` horizontal
# layers by cell centroid; at lift k the cells of layers <= k are active, the others keep a
# stiffness `soft` times smaller and no weight; the weight of layer k is applied and one
# linear drained solve gives the increment, with the tangent of Hujeux's nonlinear elasticity
# K = K_i (p/p_ref)^n, G = G_i (p/p_ref)^n at the current stress (|p| floored at `p_floor`);
# stress increments are added at every point (soft ones too), so the sum is in discrete
# equilibrium with the full weight to round-off (reported as `construction_residual`).
# Displacements are reset to zero after construction (standard practice; the dynamic run's
# Omega_0 is the built dam). Points left with |p'| < 1 kPa (near the crest) get an isotropic
# shift to 1 kPa (counted in `construction_floored`). The Hujeux radii then come from
# :meth:`~dolfinx_meshfree.materials.hujeux.Hujeux.initial_state` with ``init_pc="harden"``
# (where |p'| > d |p_c0|, e.g. the lower core, the point starts normally consolidated).
#
# **Densities.** Per zone (``data/infiernillo_materials.toml``: saturated bulk densities,
# 2000-2050 kg/m^3, an assumption of the reference note §3): the driver takes rho per
# quadrature point, in the construction weight, the mass matrix and the base-acceleration load;
# the area-weighted mean (2004 kg/m^3) is reported as ``density``.
#
# **drainage=coupled** (beyond the thesis, which blames its frequency shift on the drained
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
# the foundation rock (``rock_density``, ``rock_vs``, ``rock_vp``) on the dam's base, the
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
# **Other assumptions** (see docs/infiernillo.md): the synthetic INCM stand-in of
# seismic.py unless `record=<path>` is given (``record_scale`` scales it, 0: no input),
# Rayleigh damping of 2 % at 2 and 6 Hz (`rayleigh=0,0` for none, the thesis's unstated
# choice: without it the crest node rattles).

from __future__ import annotations

import dataclasses
import json
import resource
import time
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse.linalg as spla

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.solvers.newmark import make_scheme

NAME = "infiernillo"
SUMMARY = "El Infiernillo dam, 1979 earthquake: staged construction + seismic run (thesis §4.4)"
REQUIRED_GROUPS = ("core", "filter", "transition", "rockfill", "base", "upstream_face", "CC", "DM")
ZONES = ("core", "filter", "transition", "rockfill")
#: meshfree defaults of the thesis (§4.4.2.3): linear basis, modified (interpolating) quartic
#: polynomial weights for EFGM / RKPM; RPIM gets Wendland C2 from the scene registry.
MESHFREE_DEFAULTS = {"kernel": "quartic", "interpolating": True, "support": 2.0}
#: thesis Table 4.2 (s, AMD Athlon 1.2 GHz, 2002) and Table 4.3 (peak frequency Hz, "PGA" g)
THESIS_CPU = {"rpim": 25670.0, "rkpm": 26612.0, "efgm": 32718.0, "fem": 30700.0}
THESIS_T43 = {
    "recorded": ("1.3", "1.9"), "rpim": ("2.7", "1.6"), "rkpm": ("2.1", "1.4"),
    "efgm": ("0.4 / 1.5 / 5.6", "3.3 / 2.5 / 3.2"), "fem": ("3.5", "1.9"),
}  # fmt: skip
G_STD = 9.80665
Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys), SI units."""

    level: int = 0  # mesh level: 0 = thesis-like (379 nodes), each level halves the size
    mesh_size: float = 0.0  # [m]; 0: level_mesh_size(level)
    cell: Literal["quadrilateral", "triangle", "mixed"] = "quadrilateral"
    dm: Literal["crest", "face"] = "crest"  # DM: downstream crest edge or mid downstream face
    duration: float = 20.0  # shaking simulated [s] (thesis: 20 s)
    dt: float = 0.02  # time step [s] (thesis: 0.02 s, 1000 steps)
    component: Literal["horizontal", "vertical", "both"] = "both"  # thesis: both = record
    record: str = "synthetic"  # "synthetic" (shipped INCM stand-in) or a two-column file t, a
    record_unit: Literal["g", "m/s2"] = "g"  # unit of the acceleration column of `record`
    law: Literal["hujeux", "elastic"] = "hujeux"
    stiffness_unit: float = 100.0e6  # Pa per Table 4.1 unit (study dam-modes)
    hujeux_tangent: Literal["continuum", "elastic"] = "continuum"  # Hujeux tangent operator
    rate: Literal[
        "small", "jaumann", "hughes-winget", "green-naghdi", "ul-plain", "tl-incremental"
    ] = "jaumann"  # the thesis's rate; both run the 20 s record with the line search
    drainage: Literal["drained", "coupled"] = "drained"  # coupled: u-p, per-zone permeability
    base: Literal["rigid", "compliant"] = "rigid"  # compliant: Lysmer-Kuhlemeyer rock base
    reservoir: bool = False  # hydrostatic water load on the upstream face (construction + run)
    reservoir_level: float = 134.0  # water height above the base [m] (NAMO ~El. 169 - 35)
    permeability_factor: float = 1.0  # coupled: factor on every zone's conductivity (toml)
    fluid_compressibility: float = 4.5e-10  # coupled: beta_w of water [1/Pa] (= [Pa^-1])
    record_scale: float = 1.0  # factor on the input record (0: no seismic input)
    rock_density: float = 2600.0  # compliant base: foundation rock density [kg/m^3]
    rock_vs: float = 2000.0  # compliant base: rock shear-wave speed [m/s]
    rock_vp: float = 3464.0  # compliant base: rock P-wave speed [m/s] (nu = 0.25)
    lifts: int = 10  # construction layers
    soft: float = 1.0e-6  # stiffness factor of not-yet-placed layers
    p_floor: float = 50.0e3  # |p'| floor of the construction moduli [Pa]
    # Rayleigh (alpha [1/s], beta [s]): 2 % at 2 and 6 Hz (el-infiernillo.md §6 suggests 1-2 %
    # if the undamped run is noisy: it is, the crest node rattles to 6 g in 2 s; thesis: none)
    rayleigh: tuple[float, ...] = (0.377, 7.96e-4)
    newton: Literal["full", "modified"] = "full"  # thesis: modified (L10467); it diverges here
    integrator: Literal["newmark", "generalized-alpha", "hht"] = "newmark"  # see docs/ (time)
    rho_inf: float = 1.0  # generalized-alpha: 0..1, hht: 0.5..1 (ignored by newmark)
    tol: float = 1.0e-2  # relative Newton tolerance (increments; residuals against ||M g||, the
    # loads and the step's own first residual: solvers.dynamic._step), loose until the implicit
    # Hujeux law lands: it is above the floor the explicitly sub-stepped Hujeux update leaves (its
    # result jumps with the increment at mechanism reversals: 1e-3 stalls in the strong motion;
    # 1e-2 vs 3e-3: settlement +3 %)
    max_iterations: int = 12  # Newton iterations before a step is halved
    line_search: int = 3  # backtracking halvings of a Newton step that raises the residual
    quad_degree: int = 0  # 0: 2 for fem-q1 (2x2), 4 otherwise (3x3 Gauss, as the thesis)
    methods: tuple[str, ...] = ()  # compare several methods in one run (default: --method)
    checkpoint: float = 0.0  # write a checkpoint at this time [s] (0: none)
    stop: float = 0.0  # stop at this time [s] (0: duration); with checkpoint: a stopped run
    restart: str = ""  # continue from this checkpoint .npz (written by checkpoint=...)
    output_every: int = 1  # record histories every n steps

    def check(self) -> None:
        """Validate values (InputError names the key and the fix)."""
        if self.mesh_size < 0 or self.level < 0:
            raise InputError("mesh_size >= 0 (0: from level) and level >= 0 required")
        if not (self.dt > 0 and self.duration >= self.dt):
            raise InputError(f"dt={self.dt}, duration={self.duration}: need 0 < dt <= duration")
        if self.lifts < 1 or not 0 < self.soft < 1 or self.p_floor <= 0:
            raise InputError("lifts >= 1, 0 < soft < 1 and p_floor > 0 required")
        if len(self.rayleigh) != 2 or min(self.rayleigh) < 0:
            raise InputError(f"rayleigh={self.rayleigh}: give alpha,beta >= 0")
        if self.max_iterations < 1 or self.line_search < 0:
            raise InputError("max_iterations >= 1 and line_search >= 0 (0: off) required")
        if not self.stiffness_unit > 0 or not self.tol > 0 or self.output_every < 1:
            raise InputError("stiffness_unit > 0, tol > 0 and output_every >= 1 required")
        if self.checkpoint < 0 or self.stop < 0 or self.stop > self.duration:
            raise InputError("checkpoint >= 0 and 0 <= stop <= duration required")
        if not (np.isfinite(self.permeability_factor) and self.permeability_factor > 0):
            raise InputError(f"permeability_factor={self.permeability_factor}: give a finite "
                             "factor > 0 on the zones' hydraulic conductivities")
        if not (np.isfinite(self.fluid_compressibility) and self.fluid_compressibility >= 0):
            raise InputError(f"fluid_compressibility={self.fluid_compressibility}: give beta_w "
                             ">= 0 in 1/Pa (water: 4.5e-10)")
        if not (np.isfinite(self.record_scale) and self.record_scale >= 0):
            raise InputError(f"record_scale={self.record_scale}: give a factor >= 0 (0: no input)")
        if not (self.rock_density > 0 and self.rock_vs > 0 and self.rock_vp > self.rock_vs):
            raise InputError(
                f"rock_density={self.rock_density}, rock_vs={self.rock_vs}, rock_vp="
                f"{self.rock_vp}: need density > 0 [kg/m^3] and 0 < vs < vp [m/s]"
            )
        if self.reservoir and not 0 < self.reservoir_level < _core_top():
            raise InputError(f"reservoir_level={self.reservoir_level}: give a water height in "
                             "(0, 143) m above the base (below the top of the core)")


def _core_top() -> float:
    from dolfinx_meshfree.meshing.infiernillo import section

    sec = section()
    return sec.height - sec.cap


# ## Mesh and zones


def mesh(p: Parameters, msh_path: str | None = None):
    """The meshed maximum section (``meshing.infiernillo``) at ``mesh_size`` or ``level``."""
    from dolfinx_meshfree.meshing import build
    from dolfinx_meshfree.meshing.infiernillo import infiernillo, level_mesh_size

    size = p.mesh_size or level_mesh_size(p.level, p.cell)
    return build(infiernillo, cell=p.cell, mesh_size=size, dm=p.dm, msh_path=msh_path)


def zone_data() -> dict[str, Any]:
    """``data/infiernillo_materials.toml`` as a dict."""
    path = resources.files("dolfinx_meshfree") / "data" / "infiernillo_materials.toml"
    return tomllib.loads(path.read_text())


def zone_of_points(tm: Any, cell_of_point: npt.NDArray[np.int32]) -> npt.NDArray[np.int64]:
    """Index into :data:`ZONES` of the zone of each quadrature point; InputError if none."""
    ncells = tm.mesh.topology.index_map(tm.mesh.topology.dim).size_local
    zc = np.full(ncells, -1, dtype=np.int64)
    for z, name in enumerate(ZONES):
        cells = tm.cells(name)
        zc[cells[cells < ncells]] = z
    zq = zc[cell_of_point]
    if np.any(zq < 0):
        raise InputError(f"{int(np.sum(zq < 0))} quadrature points lie outside the zones {ZONES}")
    return zq


def zone_field(key: str, zq: npt.NDArray[np.int64]) -> Array:
    """Per-point values (nq,) of the zone entry ``key`` of the toml (e.g. ``density``)."""
    zones = zone_data()["zones"]
    return np.array([float(zones[z][key]) for z in ZONES])[zq]


def area_mean(quad: Any, values: Array) -> float:
    """Area-weighted mean of per-point values (e.g. the mixture density reported in metrics)."""
    return float(np.sum(quad.w * values) / np.sum(quad.w))


def zone_laws(p: Parameters) -> dict[str, Any]:
    """Law per zone: Hujeux (Table 4.1, moduli x stiffness_unit / 1 MPa) or Hooke stand-ins."""
    data = zone_data()["zones"]
    laws = {}
    for z in ZONES:
        if p.law == "elastic":
            from dolfinx_meshfree.materials import Hooke

            u = p.stiffness_unit
            K, G = u * data[z]["table41_K_i"], u * data[z]["table41_G_i"]
            laws[z] = Hooke(9 * K * G / (3 * K + G), (3 * K - 2 * G) / (2 * (3 * K + G)))
        else:
            from dolfinx_meshfree.materials.hujeux import hujeux_data_path, load_hujeux_params

            name = Path(data[z]["hujeux"]).stem
            law = load_hujeux_params(hujeux_data_path(name), init_pc="harden",
                                     tangent=p.hujeux_tangent)
            f = p.stiffness_unit / 1.0e6  # the toml files hold the 1 MPa reading
            laws[z] = dataclasses.replace(law, k=law.k * f, g=law.g * f)
    return laws


def _elastic_parameters(laws: dict[str, Any], zq: npt.NDArray[np.int64]):
    """Per point K_ref, G_ref [Pa], exponent n, |p_ref| [Pa] of the construction tangent."""
    K, G, n, pref = (np.zeros(len(zq)) for _ in range(4))
    for z, name in enumerate(ZONES):
        law, sel = laws[name], zq == z
        if hasattr(law, "k"):  # Hujeux: K = k (p/pref)^n
            K[sel], G[sel], n[sel], pref[sel] = law.k, law.g, law.n, abs(law.pref)
        else:  # Hooke
            mu = law.E / (2 * (1 + law.nu))
            K[sel], G[sel], n[sel], pref[sel] = law.E / (3 * (1 - 2 * law.nu)), mu, 0.0, 1.0
    return K, G, n, pref


def _isotropic(K: Array, G: Array) -> Array:
    """Per point isotropic tensors (nq, 3, 3, 3, 3) from bulk and shear moduli."""
    d = np.eye(3)
    II = np.einsum("ij,kl->ijkl", d, d)
    Isym = 0.5 * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
    lam = K - 2.0 * G / 3.0
    return lam[:, None, None, None, None] * II + 2.0 * G[:, None, None, None, None] * Isym


# ## Staged construction (drained, soft-element activation)


def _water_traction(p: Parameters, rho_w: float = 1000.0):
    """Total traction -p_w N of the reservoir on the upstream face, p_w = rho_w g (h_w - y)+."""

    def value(X: Array, N: Array, t: float = 0.0) -> Array:
        pw = rho_w * G_STD * np.maximum(p.reservoir_level - X[:, 1], 0.0)
        return -pw[:, None] * N

    return value


# ## Pore water (drainage=coupled)


def phreatic_level(p: Parameters, x: Array) -> Array:
    """Height h(x) [m] of the phreatic surface above the base (0: none; reservoir=false: 0).

    Documented assumption (no seepage analysis of the dam is available): the reservoir level
    h_w upstream of the core (shells, transitions and filters there are 1e5-1e7 times more
    permeable than the core, so they are at the reservoir's head); across the core a straight
    line from the upstream core face at the reservoir level to the downstream toe of the core
    (x = core_base / 2, y = 0), the chord a Casagrande parabola would bend; downstream of the
    core no water (tailwater at the base level, y = 0).
    """
    from dolfinx_meshfree.meshing.infiernillo import section

    x = np.asarray(x, dtype=np.float64)
    if not p.reservoir:
        return np.zeros_like(x)
    sec = section()
    y1 = sec.height - sec.cap
    hw = p.reservoir_level
    half = sec.core_base / 2 + (sec.core_crest / 2 - sec.core_base / 2) * min(hw, y1) / y1
    xu, xd = -half, sec.core_base / 2
    return np.where(x <= xu, hw, np.where(x >= xd, 0.0, hw * (xd - x) / (xd - xu)))


def initial_pore_pressure(p: Parameters, X: Array, rho_w: float = 1000.0) -> Array:
    """p0 = rho_w g max(h(x) - y, 0) [Pa] (p > 0 in compression; 0 above the phreatic line)."""
    X = np.asarray(X, dtype=np.float64)
    return rho_w * G_STD * np.maximum(phreatic_level(p, X[:, 0]) - X[:, 1], 0.0)


def hydraulic_fields(p: Parameters, zq: npt.NDArray[np.int64], xq: Array) -> dict[str, Array]:
    """Per-point n0 [-], mobility k/mu [m^2/(Pa s)] and Darcy fluid density [kg/m^3].

    The toml's hydraulic conductivities k_h [m/s] (times ``permeability_factor``) become
    mobilities once, here: k/mu = k_h / (rho_w g) (:func:`~dolfinx_meshfree.physics.biot.
    darcy_mobility`). Darcy's fluid-weight term rho_w g of (3.117) is kept below the phreatic
    surface, where p0 is hydrostatic (zero flux), and dropped above it, where p0 = 0: there a
    saturated model with the weight term would let water fall at k_h (1e-2 m/s in the
    rockfill) from the drained faces into the dry shells; without it p0 = 0 is steady and p is
    the excess over it. So the initial p0 is a steady state of Darcy's law except across the
    core (the seepage through it, 1e-9 m/s, negligible over the shaking).
    """
    from dolfinx_meshfree.physics.biot import darcy_mobility

    meta = zone_data()["meta"]
    rho_w, g = float(meta["water_density"]), float(meta["gravity"])
    zones = zone_data()["zones"]
    mobility = np.array([  # [m^2/(Pa s)] from k_h [m/s], per zone
        darcy_mobility(hydraulic_conductivity=float(zones[z]["hydraulic_conductivity"])
                       * p.permeability_factor, rho_w=rho_w, g=g) for z in ZONES
    ])[zq]
    below = xq[:, 1] < phreatic_level(p, xq[:, 0])
    return {"n0": zone_field("porosity", zq), "mobility": mobility,
            "rho_w": np.where(below, rho_w, 0.0)}


def pressure_space(method: str, tm: Any, settings: Any) -> tuple[Any, str]:
    """Pressure space of a coupled run and the stabilisation it needs.

    FEM: ``fem-q2`` -> Taylor-Hood Q2/Q1 (inf-sup stable, no stabilisation); ``fem-q1`` ->
    equal order Q1/Q1 with the projection stabilisation (the thesis's equal order, the same
    treatment as the meshfree pairs, and a third of the Q2/Q1 cost). Meshfree: the same space
    (nodes, basis, kernel) for p, ``stabilization=projection``.
    """
    from dolfinx_meshfree.spaces import make_space

    if method == "fem-q2":
        return make_space("fem-q1", tm.mesh), "none"
    if method == "fem-q1":
        return make_space("fem-q1", tm.mesh), "projection"
    return make_space(method, tm.mesh, settings), "projection"


def inside_polygon(xy: Array, poly: Array, tol: float = 1e-6) -> npt.NDArray[np.bool_]:
    """Points (n, 2) inside or on a convex counter-clockwise polygon (m, 2)."""
    inside = np.ones(len(xy), bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        e = b - a
        cross = e[0] * (xy[:, 1] - a[1]) - e[1] * (xy[:, 0] - a[0])
        inside &= cross >= -tol * np.linalg.norm(e)
    return inside


# ## Compliant base (base=compliant)


def base_velocity(p: Parameters, rec: Any):
    """v_out(t) (2,) [m/s]: the outcrop velocity of the record (exact for piecewise-linear a)."""
    from dolfinx_meshfree import seismic

    comp = {"horizontal": (1.0, 0.0), "vertical": (0.0, 1.0), "both": (1.0, 1.0)}[p.component]
    c = p.record_scale * np.array(comp)
    v, _ = seismic.integrate(rec)
    t_rec = rec.t - rec.t[0]

    def vout(t: float) -> Array:
        return c * float(np.interp(t, t_rec, v, right=float(v[-1])))

    return vout


def rock_boundary(p: Parameters):
    """The Lysmer-Kuhlemeyer dashpots of the foundation rock on ``base``."""
    from dolfinx_meshfree.solvers.boundary import Absorbing

    return Absorbing("base", p.rock_density, p.rock_vp, p.rock_vs)


def static_base_reaction(s: Any, state: Any) -> Array:
    """Constant nodal loads (N_u d,): the static residual of the built dam ``state``.

    The driver's own residual (static: no inertia, damping or time terms) at U = 0, sigma0,
    p0, weight and water. On the base DOFs it is minus the reaction of the fixed construction
    base; elsewhere it is round-off (1e-14 of the weight, the construction being in discrete
    equilibrium). Applied as a constant load (``Model.nodal_loads`` is subtracted from R_u) it
    keeps the dam exactly at rest on the dashpots without input: the residual is then exactly
    zero, not round-off.
    """
    from dolfinx_meshfree.solvers import dynamic as dyn

    s0 = dataclasses.replace(s, options=dataclasses.replace(s.options, mode="static"),
                             damping=None)
    ev = dyn.evaluate(s0, state, state.U, state.P, 1.0, 0.0, {}, tangent=False)
    return np.array(ev.R[:s.nu_dofs])


def construct(
    p: Parameters, tm: Any, space: Any, quad: Any, op: Any, laws: dict, zq: npt.NDArray[np.int64],
    rho: float | Array, p0: Array | None = None,
) -> tuple[Array, dict[str, float]]:
    """Initial effective stress (nq, 3, 3) [Pa] of the built dam and construction diagnostics.

    See the module text for the scheme. The base is fixed (strong: ``space`` must be
    interpolating, as all the thesis's methods are). ``rho``: mixture density [kg/m^3], one
    value or per point (nq,). ``p0``: initial pore pressure at the points (nq,) [Pa] of a
    coupled run (None: drained): the last stage ("impoundment", with the reservoir traction if
    ``reservoir``) adds the effective-stress load int p0 div w, so that sigma' - p0 1 is in
    discrete equilibrium with the weight and the water.
    """
    from dolfinx_meshfree.assembly import assemble_matrix, assemble_vector, sparsity
    from dolfinx_meshfree.quadrature import facet_quadrature
    from dolfinx_meshfree.solvers.boundary import facet_load
    from dolfinx_meshfree.solvers.static import _boundary_nodes

    nq, d = quad.size, 2
    Kref, Gref, n, pref = _elastic_parameters(laws, zq)
    ncell = int(quad.cell.max()) + 1
    counts = np.bincount(quad.cell, minlength=ncell)
    y_cell = np.bincount(quad.cell, quad.x[:, 1], minlength=ncell) / np.maximum(counts, 1)
    height = float(tm.mesh.geometry.x[:, 1].max())
    layer = np.minimum((y_cell[quad.cell] / height * p.lifts).astype(int), p.lifts - 1)
    base = _boundary_nodes(tm, space, "base")
    fixed = np.concatenate([base * d, base * d + 1])
    free = np.setdiff1d(np.arange(op.n * d), fixed)
    pattern = sparsity(op, op)
    sigma = np.zeros((nq, 3, 3))
    gvec = np.array([0.0, -G_STD])
    rho_col = np.reshape(rho, (-1, 1)) if np.ndim(rho) else rho
    pore = p0 is not None and bool(np.any(p0))
    stages = list(range(p.lifts)) + (["reservoir"] if p.reservoir or pore else [])
    for k in stages:
        active = np.ones(nq, bool) if k == "reservoir" else layer <= k
        pm = np.maximum(-np.trace(sigma, axis1=1, axis2=2) / 3.0, p.p_floor)
        fac = (pm / pref) ** n * np.where(active, 1.0, p.soft)
        C = _isotropic(Kref * fac, Gref * fac)
        a = np.zeros((nq, d, 1 + d, d, 1 + d))
        a[:, :, 1:, :, 1:] = C[:, :d, :d, :d, :d]
        Kmat = assemble_matrix(op, op, a, pattern)
        if k == "reservoir":
            F = np.zeros(op.n * d)
            if p.reservoir:
                fq = facet_quadrature(tm.mesh, tm.facets("upstream_face"), 3)
                F += facet_load(space.operators(fq), _water_traction(p)(fq.x, fq.normal))
            if pore:  # int p0 div w: buoyancy and seepage forces on the skeleton
                f = np.zeros((nq, d, 1 + d))
                f[:, :, 1:] = p0[:, None, None] * np.eye(d)
                F += assemble_vector(op, f)
        else:
            f = np.zeros((nq, d, 1 + d))
            f[:, :, 0] = rho_col * gvec[None, :] * (layer == k)[:, None]
            F = assemble_vector(op, f)
        du = np.zeros(op.n * d)
        du[free] = spla.spsolve(Kmat[free][:, free].tocsc(), F[free])
        _, gu = op.interpolate(du.reshape(-1, d))
        eps = np.zeros((nq, 3, 3))
        eps[:, :d, :d] = 0.5 * (gu + np.swapaxes(gu, 1, 2))
        sigma = sigma + np.einsum("qijkl,qkl->qij", C, eps)
    # equilibrium of the summed stresses with the weight (and water) on the free DOFs
    f = np.zeros((nq, d, 1 + d))
    f[:, :, 0] = -rho_col * gvec[None, :]
    f[:, :, 1:] = sigma[:, :d, :d]
    if pore:
        f[:, :, 1:] -= p0[:, None, None] * np.eye(d)
    R = assemble_vector(op, f)
    f_w = np.zeros((nq, d, 1 + d))
    f_w[:, :, 0] = -rho_col * gvec[None, :]
    weight = np.linalg.norm(assemble_vector(op, f_w)[free])
    if p.reservoir:
        fq = facet_quadrature(tm.mesh, tm.facets("upstream_face"), 3)
        R -= facet_load(space.operators(fq), _water_traction(p)(fq.x, fq.normal))
    residual = float(np.linalg.norm(R[free]) / weight)
    info = {
        "construction_residual": residual,
        "base_sigma_yy_min": float(sigma[:, 1, 1].min()),
    }
    return sigma, info


def tension_points(sigma: Array, threshold: float = -1.0e3) -> npt.NDArray[np.bool_]:
    """Points whose largest principal stress is above ``threshold`` [Pa] (tension or ~zero).

    The elastic construction leaves such points near the crest (the cap over the softer core
    hangs on the shells; a coarse-mesh arching artefact: 59 of 1324 points for FEM Q1 on the
    default mesh). Hujeux cannot start there (its tension cut would return the stress at t = 0
    and its switch makes Newton stall), so they keep the linear elastic rockfill stand-in
    (zone ``tension-cap`` of the zoned law).
    """
    return np.linalg.eigvalsh(sigma)[:, -1] > threshold


def consolidated_state(law: Any, sigma: Array, target: float = 0.98) -> dict[str, Array]:
    """Hujeux internal variables at ``sigma`` with a per-point critical pressure p_c.

    hujeux-law.md §6 starts every point at the zone's p_c0 (``init_pc="harden"`` raises p_c
    only where |p| > d |p_c0|, to r_4 = 1). For the K0-like construction stresses that puts the
    core (b = 0.9, Cam-clay-like surface) outside its deviatoric surfaces: at r_4 = 1 the
    surface shrinks to its tip, and the first update would return the stress without strain
    (an unbalanced load at t = 0). Here p_c is chosen per point as the smallest |p_c| >=
    |p_c0| that keeps every mechanism inside: rho_k <= ``target`` (F_k >= q_k / (target sin phi
    |p_k|), i.e. |p_c| >= |p_k| exp(-(1 - q_k/(target sin phi |p_k|)) / b)) and r_4 <= 1
    (|p_c| >= |p| / d); eps_v^p = -ln(p_c / p_c0) / beta records that hardening (the
    construction's plastic compaction). The radii come from the law's own ``initial_state``.
    """
    from dolfinx_meshfree.materials import _hujeux_kernel as K

    sigma = np.asarray(sigma, dtype=np.float64)
    p = np.trace(sigma, axis1=1, axis2=2) / 3.0 - law.ptrac
    need = np.maximum(abs(law.pco), np.abs(p) / law.d)
    sphi = np.sin(np.radians(law.phi))
    for k in range(3):  # mechanism planes: a fixed axis
        i, j = (k + 1) % 3, (k + 2) % 3
        pk = np.abs(0.5 * (sigma[:, i, i] + sigma[:, j, j]) - law.ptrac)
        qk = np.hypot(0.5 * (sigma[:, i, i] - sigma[:, j, j]), sigma[:, i, j])
        ratio = qk / (target * sphi * np.maximum(pk, 1e-30))
        if law.b > 0:
            # capped at |p_c| = 50 |p_k|: beyond that the point keeps returning (reported)
            need = np.maximum(need, pk * np.exp(np.minimum(-(1.0 - ratio) / law.b, np.log(50.0))))
    need = need * (1.0 + 1e-9)
    rows = [  # once per run, outside any hot loop: the law's radii at each point's own p_c
        dataclasses.replace(law, pco=-float(c), init_pc="error").initial_state(sigma[q:q + 1])
        ["hujeux"] for q, c in enumerate(need)
    ]
    st = np.concatenate(rows) if rows else np.zeros((0, K.NS))
    st[:, K.EVP] = -np.log(need / abs(law.pco)) / law.beta
    return {"hujeux": st}


def initial_law_state(law: Any, sigma0: Array) -> tuple[dict[str, Array], dict[str, float]]:
    """Zoned law state at the construction stress (:func:`consolidated_state` for Hujeux).

    Also reports how far one update with a zero strain increment moves the stress (0 for a
    consistent start) as ``initial_return`` [Pa].
    """
    out: dict[str, Array] = {}
    for z, (name, zl) in enumerate(law.laws.items()):
        idx = law.points(z)
        st = consolidated_state(zl, sigma0[idx]) if hasattr(zl, "pco") else zl.initial_state(
            sigma0[idx])
        out.update({f"{name}/{k}": v for k, v in st.items()})
    s1, _, _ = law.update(sigma0, out, np.zeros_like(sigma0))
    return out, {"initial_return": float(np.max(np.abs(s1 - sigma0)))}


def start_law(p: Parameters, laws: dict[str, Any], zq: npt.NDArray[np.int64], sigma0: Array
              ) -> tuple[Any, dict[str, Array], dict[str, Any]]:
    """The zoned law of the run and its state at the construction stress.

    Hujeux: points in tension (:func:`tension_points`) and points the consistent start cannot
    hold (one zero-increment update moves their stress by more than 1e-6 of max |sigma0|:
    effective stresses beyond the failure surfaces, e.g. the upstream core under the seepage
    force of a full reservoir in a coupled run) keep the linear elastic rockfill stand-in
    (zone ``tension-cap``); their counts are ``tension_points`` and ``inadmissible_points``.
    The drained default start has none of the second kind. A restart rebuilds the zones the
    same way from the checkpoint's sigma0 (the state at t = 0 is also what the compliant base's
    static reaction needs).
    """
    from dolfinx_meshfree.materials.zoned import Zoned

    zq = zq.copy()
    info: dict[str, Any] = {}
    if p.law != "hujeux":
        law = Zoned(laws, zq)
        st, inf = initial_law_state(law, sigma0)
        return law, st, {**info, **inf}
    tens = tension_points(sigma0)
    zq[tens] = len(ZONES)
    info["tension_points"] = int(tens.sum())
    laws = {**laws, "tension-cap": zone_laws(dataclasses.replace(p, law="elastic"))["rockfill"]}
    law = Zoned(laws, zq)
    st, inf = initial_law_state(law, sigma0)
    s1, _, _ = law.update(sigma0, st, np.zeros_like(sigma0))
    moved = np.abs(s1 - sigma0).max(axis=(1, 2)) > 1e-6 * np.abs(sigma0).max()
    info["inadmissible_points"] = int(moved.sum())
    if moved.any():
        zq[moved] = len(ZONES)
        law = Zoned(laws, zq)
        st, inf = initial_law_state(law, sigma0)
    return law, st, {**info, **inf}


# ## Seismic input


def base_record(p: Parameters):
    """The input record (seismic.Record in m/s^2)."""
    from dolfinx_meshfree import seismic

    if p.record == "synthetic":
        return seismic.shipped_record()
    return seismic.load_record(p.record, p.record_unit, dt=None)


def base_acceleration(p: Parameters, rec: Any):
    """a_b(t) (2,) [m/s^2]: the record x record_scale on the chosen components (0 after it)."""
    comp = {"horizontal": (1.0, 0.0), "vertical": (0.0, 1.0), "both": (1.0, 1.0)}[p.component]
    c = p.record_scale * np.array(comp)

    def ab(t: float) -> Array:
        return c * float(np.interp(t, rec.t - rec.t[0], rec.a, right=0.0))

    return ab


# ## One method: construction, seismic run, histories


def _checkpoint_signature(p: Parameters, method: str) -> str:
    keep = {k: v for k, v in dataclasses.asdict(p).items()
            if k not in ("checkpoint", "stop", "restart", "methods", "output_every")}
    return json.dumps({"method": method, **keep}, sort_keys=True, default=str)


def save_checkpoint(path: Path, state: Any, sigma0: Array, p: Parameters, method: str,
                    times: list, records: list, info: dict) -> None:
    """Write the committed state (and the histories so far) to ``path`` (.npz, lossless)."""
    arrays = {f"law::{k.replace('/', '::')}": v for k, v in state.law_state.items()}
    np.savez(
        path, t=state.t, U=state.U, V=state.V, A=state.A, P=state.P, Pd=state.Pd,
        sigma=state.sigma, grad_u=state.grad_u, sigma0=sigma0, times=np.asarray(times),
        records=np.asarray(records), signature=_checkpoint_signature(p, method),
        info=json.dumps(info), **arrays,
    )


def load_checkpoint(path: str, p: Parameters, method: str):
    """(state, sigma0, times, records, info) from a checkpoint; InputError if it does not fit."""
    from dolfinx_meshfree.solvers.dynamic import State

    if not Path(path).is_file():
        raise InputError(f"restart={path!r}: checkpoint file not found")
    with np.load(path) as z:
        if str(z["signature"]) != _checkpoint_signature(p, method):
            raise InputError(
                f"restart={path!r} was written with other parameters or method; rerun with the "
                f"same --method and --set values as the checkpointed run"
            )
        law_state = {k[5:].replace("::", "/"): z[k] for k in z.files if k.startswith("law::")}
        state = State(float(z["t"]), z["U"], z["V"], z["A"], z["P"], z["Pd"], z["sigma"],
                      law_state, z["grad_u"])
        return (state, z["sigma0"], list(z["times"]), [r for r in z["records"]],
                json.loads(str(z["info"])))


def run_method(p: Parameters, method: str, settings: Any, out: Path | None,
               tm: Any = None) -> dict[str, Any]:
    """Construction and seismic run of one method; returns histories, final state, metrics."""
    from dolfinx_meshfree.meshing.infiernillo import (
        locate_vertices,
        monitoring_points,
        nested_trapezoids,
        section,
    )
    from dolfinx_meshfree.physics.biot import BiotParameters
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.solvers import dynamic as dyn
    from dolfinx_meshfree.solvers.boundary import Displacement, Pressure, Traction, incident_wave
    from dolfinx_meshfree.solvers.static import _boundary_nodes
    from dolfinx_meshfree.spaces import FE_METHODS, is_interpolating, make_space

    cpu0, wall0 = time.process_time(), time.perf_counter()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    tm = tm if tm is not None else mesh(p)
    tm.require(REQUIRED_GROUPS)
    timings["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if method not in FE_METHODS and method in ("rpim", "pim", "csrbf", "rki", "cpum"):
        settings = dataclasses.replace(settings, interpolating=False)  # Kronecker already
    space = make_space(method, tm.mesh, settings)
    if not is_interpolating(space):
        raise InputError(
            f"method {method} with interpolating=false: the zoned laws need strong base "
            "conditions; use --set interpolating=true (the thesis's modified weights)"
        )
    coupled = p.drainage == "coupled"
    compliant = p.base == "compliant"
    qdeg = p.quad_degree or (2 if method == "fem-q1" else 4)
    quad = cell_quadrature(tm.mesh, qdeg)
    op = space.operators(quad)
    p_space, stabilization, opp = None, "none", None
    if coupled:
        p_space, stabilization = pressure_space(method, tm, settings)
        opp = p_space.operators(quad)
    timings["shape_functions"] = time.perf_counter() - t0
    zq = zone_of_points(tm, quad.cell)
    laws = zone_laws(p)
    rho = zone_field("density", zq)  # per zone, saturated (toml)
    P0, p0_q, hydro = np.zeros(0), None, {}
    if coupled:
        P0 = initial_pore_pressure(p, p_space.node_coordinates())
        p0_q = opp.interpolate(P0[:, None])[0][:, 0]  # the driver's p at the points
        hydro = hydraulic_fields(p, zq, quad.x)
    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    if p.restart:
        state0, sigma0, times_done, records, info = load_checkpoint(p.restart, p, method)
    else:
        sigma0, info = construct(p, tm, space, quad, op, laws, zq, rho, p0_q)
        state0, times_done, records = None, [], []
    law, law_state0, info_ls = start_law(p, laws, zq, sigma0)
    if not p.restart:
        info.update(info_ls)
    pts = monitoring_points(dm="crest") if p.dm == "crest" else monitoring_points(dm="face")
    node = locate_vertices(space.node_coordinates(), pts)
    rec = base_record(p)
    ab = base_acceleration(p, rec)
    zero = lambda X, t: np.zeros((len(X), 2))  # noqa: E731
    tractions = [Traction("upstream_face", _water_traction(p))] if p.reservoir else []
    displacements, absorbing = [Displacement("base", (0, 1), zero)], []
    if compliant:  # total displacements; dashpots + incident wave instead of the rigid base
        rock = rock_boundary(p)
        vout = base_velocity(p, rec)
        absorbing = [rock]
        tractions.append(incident_wave(rock, lambda t: 0.5 * vout(t)))  # outcrop: v_inc = v/2
        displacements = []
    pressures = []
    if coupled:
        p0_fun = lambda X, t: initial_pore_pressure(p, X)  # noqa: E731
        pressures = [Pressure(g, p0_fun) for g in ("upstream_face", "crest", "downstream_face")]
        params = BiotParameters(rho=rho, gravity=(0.0, -G_STD), n0=hydro["n0"],
                                beta_w=p.fluid_compressibility, mobility=hydro["mobility"],
                                rho_w=hydro["rho_w"])
    else:
        params = BiotParameters(rho=rho, gravity=(0.0, -G_STD))
    model = dyn.Model(
        tm, space, law, params, p_space=p_space, displacements=displacements,
        tractions=tractions, pressures=pressures, absorbing=absorbing, sigma0=sigma0,
        p0=P0 if coupled else None,
    )
    options = dyn.Options(
        mode="dynamic", rate=p.rate, newton=p.newton, tol_increment=p.tol, tol_residual=p.tol,
        scheme=make_scheme(p.integrator, p.rho_inf),
        max_iterations=p.max_iterations, line_search=p.line_search,
        quad_degree=qdeg, dirichlet="strong", rayleigh=tuple(p.rayleigh),
        base_acceleration=None if compliant else ab, stabilization=stabilization,
    )
    nq, z = quad.size, np.zeros((space.n, 2))
    # U = 0 on the built dam, construction stress, consistent radii, p0
    start = dyn.State(0.0, z.copy(), z.copy(), z.copy(), P0.copy(), np.zeros(P0.size), sigma0,
                      law_state0, np.zeros((nq, 2, 2)))
    if state0 is None:
        state0 = start
    timings["construction"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = dyn.setup(model, options)
    base_nodes = _boundary_nodes(tm, space, "base")
    if compliant:  # the construction's base reaction, kept as a constant load
        loads = static_base_reaction(s, start)
        model = dataclasses.replace(model, nodal_loads=loads)
        s = dataclasses.replace(s, model=model)
        interior = np.ones(space.n, bool)
        interior[base_nodes] = False
        # [N/m] on the dam, + upward / downstream (= R_u on the base: weight and water)
        info["base_reaction_vertical"] = float(loads[1::2][~interior].sum())
        info["base_reaction_horizontal"] = float(loads[0::2][~interior].sum())
        info["static_residual_interior"] = float(np.abs(loads.reshape(-1, 2)[interior]).max())
    timings["setup"] = time.perf_counter() - t0
    ic, idm = node["CC"], node["DM"]
    core_nodes, probe = np.zeros(0, np.int64), -1
    if coupled:
        Xp = p_space.node_coordinates()
        core_nodes = np.flatnonzero(inside_polygon(Xp, nested_trapezoids(section())["core"]))
        probe = int(np.argmin(np.linalg.norm(Xp - np.array([0.0, 50.0]), axis=1)))
        info["probe_xy"] = [float(v) for v in Xp[probe]]
        info["core_pressure_nodes"] = int(core_nodes.size)

    def record(state: Any, _s: Any) -> Array:
        parts = [state.U[ic], state.U[idm], state.A[ic], state.A[idm]]
        if coupled:
            dp = state.P[core_nodes] - P0[core_nodes]
            parts.append(np.array([dp.max(), dp.min(), dp.mean(), state.P[probe] - P0[probe]]))
        if compliant:
            parts += [state.U[base_nodes].mean(axis=0), state.A[base_nodes].mean(axis=0)]
        return np.concatenate(parts)

    n_steps = int(round(p.duration / p.dt))
    t_all = p.dt * np.arange(1, n_steps + 1)
    t_end = p.stop or p.duration
    segments = []
    if p.checkpoint > 0 and state0.t < p.checkpoint < t_end:
        segments = [p.checkpoint, t_end]
    else:
        segments = [t_end]
    state = state0
    iterations, relative, halvings = 0, [0.0], 0
    t0 = time.perf_counter()
    for seg_end in segments:
        ts = t_all[(t_all > state.t + 1e-9 * p.dt) & (t_all <= seg_end + 1e-9 * p.dt)]
        res = dyn.simulate(model, options, ts, record=record, state=state, prepared=s)
        iterations += res.newton_iterations
        relative += res.relative
        halvings += res.halvings
        first = 0 if not times_done else 1  # drop the repeated start record of a segment
        times_done += res.times[first:]
        records += res.records[first:]
        state = res.state
        if out is not None and p.checkpoint > 0 and abs(seg_end - p.checkpoint) < 1e-9:
            out.mkdir(parents=True, exist_ok=True)
            save_checkpoint(out / f"checkpoint_{method}.npz", state, sigma0, p, method,
                            times_done, records, info)
    timings["steps"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    times = np.asarray(times_done)
    h = np.asarray(records)  # (nt, 8 + ...): U_CC, U_DM, A_CC, A_DM, [pore], [base]
    a_b = np.array([ab(t) for t in times])
    add = np.zeros_like(a_b) if compliant else a_b  # compliant: U, A are total already
    hist = {
        "t": times, "ab_x": a_b[:, 0], "ab_y": a_b[:, 1],
        "cc_ux": h[:, 0], "cc_uy": h[:, 1], "dm_ux": h[:, 2], "dm_uy": h[:, 3],
        "cc_ax": h[:, 4] + add[:, 0], "cc_ay": h[:, 5] + add[:, 1],
        "dm_ax": h[:, 6] + add[:, 0], "dm_ay": h[:, 7] + add[:, 1],
    }  # fmt: skip
    col = 8
    if coupled:
        hist.update(core_dp_max=h[:, col], core_dp_min=h[:, col + 1],
                    core_dp_mean=h[:, col + 2], probe_dp=h[:, col + 3])
        col += 4
    if compliant:
        hist.update(base_ux=h[:, col], base_uy=h[:, col + 1], base_ax=h[:, col + 2],
                    base_ay=h[:, col + 3])
    metrics = _metrics(p, hist, rec)
    metrics.update(info)
    if coupled:
        metrics.update(_pore_metrics(hist, state, P0, core_nodes, p_space, quad, sigma0))
    metrics["cpu_time"] = cpu
    metrics["wall_time"] = timings["total"]
    metrics["newton_iterations"] = iterations
    metrics["newton_iterations_mean"] = iterations / max(len(relative) - 1, 1)
    metrics["halvings"] = halvings
    metrics["worst_relative_residual"] = float(max(relative))
    metrics["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    metrics["density"] = area_mean(quad, rho)  # area-weighted mean of the zones' rho [kg/m^3]
    metrics["steps"] = int(len(times) - 1)
    return {
        "method": method, "tm": tm, "space": space, "state": state, "history": hist,
        "metrics": metrics, "timings": timings, "dofs": int(state.U.size + state.P.size),
        "nodes": {k: space.node_coordinates()[v].tolist() for k, v in node.items()},
        "p_space": p_space, "p0": P0,
    }


def _pore_metrics(hist: dict, state: Any, P0: Array, core_nodes: Any, p_space: Any, quad: Any,
                  sigma0: Array) -> dict[str, float]:
    """Excess pore pressures in the core [Pa] and the largest ratio to the initial p' there."""
    from scipy.spatial import cKDTree

    dp = state.P[core_nodes] - P0[core_nodes]
    _, iq = cKDTree(quad.x).query(p_space.node_coordinates()[core_nodes])
    p_eff = -np.trace(sigma0[iq], axis1=1, axis2=2) / 3.0  # mean effective stress, > 0
    return {
        "core_excess_pore_pressure_max": float(np.max(hist["core_dp_max"])),
        "core_excess_pore_pressure_min": float(np.min(hist["core_dp_min"])),
        "core_excess_pore_pressure_final_max": float(dp.max()),
        "core_excess_pore_pressure_final_mean": float(dp.mean()),
        "core_excess_pore_pressure_mean_max": float(np.max(hist["core_dp_mean"])),
        # excess / initial mean effective stress (floored at 50 kPa: not the crest's few kPa)
        "core_excess_ratio_final_max": float(np.max(dp / np.maximum(p_eff, 5.0e4))),
        "probe_excess_pore_pressure_final": float(hist["probe_dp"][-1]),
        "probe_excess_pore_pressure_peak": float(np.max(np.abs(hist["probe_dp"]))),
    }


# ## Spectra and metrics

FREQS = np.logspace(np.log10(0.1), np.log10(20.0), 400)  # spectral frequencies [Hz]


def spectra(hist: dict[str, Array]) -> dict[str, Array]:
    """5 %-damped pseudo-acceleration spectra [g] of base and crest (horizontal, vertical)."""
    from dolfinx_meshfree.seismic import response_spectrum

    t = hist["t"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    T = 1.0 / FREQS
    out = {"f": FREQS, "T": T}
    for key in ("ab_x", "ab_y", "cc_ax", "cc_ay"):
        out[key] = response_spectrum(hist[key], dt, T, 0.05) / G_STD
    return out


def _metrics(p: Parameters, hist: dict[str, Array], rec: Any) -> dict[str, float]:
    from dolfinx_meshfree.seismic import peak_frequency

    sp = spectra(hist)
    crest = sp["cc_ax"] if p.component != "vertical" else sp["cc_ay"]
    base = sp["ab_x"] if p.component != "vertical" else sp["ab_y"]
    key = "cc_ax" if p.component != "vertical" else "cc_ay"
    bkey = "ab_x" if p.component != "vertical" else "ab_y"
    pga_base = float(np.max(np.abs(hist[bkey])))
    pga = float(np.max(np.abs(hist[key])))
    # displacements relative to the base (rigid: the unknowns; compliant: minus the mean
    # displacement of the base nodes, the unknowns being total)
    bx, by = (hist["base_ux"][-1], hist["base_uy"][-1]) if "base_ux" in hist else (0.0, 0.0)
    extra = {}
    if "base_ux" in hist:  # compliant: the base moves; base_pga is the outcrop record's
        a_base = hist["base_ax" if bkey == "ab_x" else "base_ay"]
        extra = {"crest_settlement_total": float(-hist["cc_uy"][-1]),
                 "crest_horizontal_total": float(hist["cc_ux"][-1]),
                 "base_horizontal": float(bx), "base_vertical": float(by),
                 "base_node_pga": float(np.max(np.abs(a_base))) / G_STD}
    return {
        "crest_settlement": float(-(hist["cc_uy"][-1] - by)),  # [m], positive downward
        "dm_horizontal": float(hist["dm_ux"][-1] - bx),  # [m], positive downstream
        "crest_horizontal": float(hist["cc_ux"][-1] - bx),
        "crest_peak_frequency": peak_frequency(sp["f"], crest, band=(0.2, 15.0)),
        "base_peak_frequency": peak_frequency(sp["f"], base, band=(0.2, 15.0)),
        "crest_pga": pga / G_STD,  # [g]
        "base_pga": pga_base / G_STD,
        "crest_amplification": pga / pga_base if pga_base > 0 else None,
        "crest_psa_peak": float(np.max(crest)),  # [g], the likely reading of Table 4.3's "PGA"
        "finite": bool(all(np.all(np.isfinite(v)) for v in hist.values())),
        **extra,
    }


# ## Outputs


def write_outputs(out: Path, runs: list[dict[str, Any]], p: Parameters) -> list[Path]:
    """Histories, spectra (CSV, PNG), displacement field (PNG, XDMF), Tables 4.2 and 4.3."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for r in runs:
        m, h = r["method"], r["history"]
        keys = list(h)
        path = out / f"histories_{m}.csv"
        np.savetxt(path, np.column_stack([h[k] for k in keys]), delimiter=",",
                   header="t [s], a_base_x, a_base_y [m/s^2] (the input record), CC ux, uy, DM ux,"
                   " uy [m] (rigid base: relative to it; compliant: total), CC ax, ay, DM ax, ay "
                   "(absolute) [m/s^2]; coupled: core_dp_max/min/mean, probe_dp = p - p0 [Pa]; "
                   "compliant: base_ux, base_uy [m], base_ax, base_ay [m/s^2] (mean of the base "
                   "nodes, total); columns: " + ",".join(keys), comments="# ")
        written.append(path)
        sp = spectra(h)
        path = out / f"spectra_{m}.csv"
        np.savetxt(path, np.column_stack([sp[k] for k in sp]), delimiter=",",
                   header="5%-damped PSA [g]; columns: " + ",".join(sp), comments="# ")
        written.append(path)
        written += _plot_histories(out, r, plt)
        written += _plot_field(out, r, plt)
        written.append(_write_xdmf(out, r))
    written.append(_plot_spectra(out, runs, plt))
    written += _tables(out, runs, p)
    return written


def _plot_histories(out: Path, r: dict, plt: Any) -> list[Path]:
    h, m = r["history"], r["method"]
    pore = "core_dp_max" in h
    fig, ax = plt.subplots(4 if pore else 3, 1, figsize=(8, 12 if pore else 9), sharex=True,
                           constrained_layout=True)
    bx, by = (h["base_ux"], h["base_uy"]) if "base_ux" in h else (0.0, 0.0)
    ref = "the mean base displacement" if "base_ux" in h else "the base"
    ax[0].plot(h["t"], (h["cc_uy"] - by) * 100, label="CC vertical (settlement < 0)")
    ax[0].plot(h["t"], (h["dm_uy"] - by) * 100, label="DM vertical")
    ax[0].set(ylabel="u_y [cm]", title=f"El Infiernillo, {m}: displacements relative to {ref}")
    ax[1].plot(h["t"], (h["cc_ux"] - bx) * 100, label="CC horizontal")
    ax[1].plot(h["t"], (h["dm_ux"] - bx) * 100, label="DM horizontal (+ downstream)")
    ax[1].set(ylabel="u_x [cm]")
    if pore:
        ax[3].plot(h["t"], h["core_dp_max"] / 1e3, label="core, largest")
        ax[3].plot(h["t"], h["core_dp_mean"] / 1e3, label="core, mean over nodes")
        ax[3].plot(h["t"], h["core_dp_min"] / 1e3, label="core, smallest")
        ax[3].plot(h["t"], h["probe_dp"] / 1e3, label="core probe (0, 50 m)")
        ax[3].set(ylabel="p - p0 [kPa]")
    ax[2].plot(h["t"], h["cc_ax"] / G_STD, lw=0.7, label="crest CC, horizontal (absolute)")
    ax[2].plot(h["t"], h["ab_x"] / G_STD, lw=0.7, label="base input, horizontal")
    ax[2].set(ylabel="a [g]")
    ax[-1].set(xlabel="t [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    path = out / f"histories_{m}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def _plot_field(out: Path, r: dict, plt: Any) -> list[Path]:
    from dolfinx_meshfree._host import dolfinx

    tm, m = r["tm"], r["method"]
    mesh = tm.mesh
    x = mesh.geometry.x[:, :2]
    u = _nodal_displacement(r)  # at geometry nodes (N, 2)
    conn = dolfinx.mesh.entities_to_geometry(
        mesh, 2, np.arange(mesh.topology.index_map(2).size_local, dtype=np.int32)
    )
    fig, ax = plt.subplots(figsize=(11, 4), constrained_layout=True)
    for c in conn:
        if len(c) == 4:
            c = c[[0, 1, 3, 2]]  # dolfinx quadrilateral order -> polygon order
        xy = x[np.r_[c, c[0]]]
        ax.plot(xy[:, 0], xy[:, 1], color="0.75", lw=0.4)
    mag = np.linalg.norm(u, axis=1)
    q = ax.quiver(x[:, 0], x[:, 1], u[:, 0], u[:, 1], mag * 100, cmap="viridis",
                  angles="xy", scale_units="xy", scale=max(mag.max(), 1e-12) / 25.0, width=0.002)
    fig.colorbar(q, ax=ax, label="|u| [cm]")
    ax.set_aspect("equal")
    ax.set(xlabel="x [m] (downstream +)", ylabel="y [m]",
           title=f"{m}: displacement at the end of shaking "
           f"(arrows x {25.0 / max(mag.max(), 1e-12):.3g})")
    path = out / f"displacement_{m}.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


def _nodal_displacement(r: dict) -> Array:
    """Final displacement at the mesh geometry nodes (N, 2) (interpolating spaces)."""
    from scipy.spatial import cKDTree

    x = r["tm"].mesh.geometry.x[:, :2]
    nc = r["space"].node_coordinates()[:, :2]
    _, idx = cKDTree(nc).query(x)
    return np.asarray(r["state"].U)[idx]


def _write_xdmf(out: Path, r: dict) -> Path:
    from dolfinx_meshfree._host import MPI, dolfinx

    mesh = r["tm"].mesh
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (2,)))
    u = dolfinx.fem.Function(V, name="u")
    from scipy.spatial import cKDTree

    xs = V.tabulate_dof_coordinates()[:, :2]
    nc = r["space"].node_coordinates()[:, :2]
    _, idx = cKDTree(nc).query(xs)
    u.x.array[:] = np.asarray(r["state"].U)[idx].ravel()
    path = out / f"displacement_{r['method']}.xdmf"
    with dolfinx.io.XDMFFile(MPI.COMM_SELF, str(path), "w") as f:
        f.write_mesh(mesh)
        f.write_function(u)
    return path


def _plot_spectra(out: Path, runs: list[dict], plt: Any) -> Path:
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    sp0 = spectra(runs[0]["history"])
    ax.semilogx(sp0["f"], sp0["ab_x"], "k--", label="base input (horizontal)")
    for r in runs:
        sp = spectra(r["history"])
        ax.semilogx(sp["f"], sp["cc_ax"],
                    label=f"crest CC, {r['method']} "
                    f"(peak {r['metrics']['crest_peak_frequency']:.2f} Hz)")
    ax.axvline(1.3, color="0.5", ls=":", label="recorded crest peak 1.3 Hz")
    ax.set(xlabel="f [Hz]", ylabel="PSA (5 %) [g]", title="El Infiernillo: response spectra")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    path = out / "spectra.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _thesis_key(m: str) -> str:
    return "fem" if m.startswith("fem") else m


def _tables(out: Path, runs: list[dict], p: Parameters) -> list[Path]:
    fastest = min(r["metrics"]["cpu_time"] for r in runs)
    lines = ["| method | dofs | steps | CPU [s] | wall [s] | extra vs fastest | thesis CPU [s] "
             "| thesis / ours (same steps) |", "|---|---|---|---|---|---|---|---|"]
    rows = ["method,dofs,steps,cpu_s,wall_s,extra_vs_fastest,thesis_cpu_s,thesis_over_ours"]
    for r in runs:
        mt = r["metrics"]
        th = THESIS_CPU.get(_thesis_key(r["method"]))
        # thesis time per 1000 steps, scaled to the steps run here
        ratio = th * mt["steps"] / 1000.0 / mt["cpu_time"] if th and mt["steps"] else None
        extra = mt["cpu_time"] / fastest - 1.0
        lines.append(f"| {r['method']} | {r['dofs']} | {mt['steps']} | {mt['cpu_time']:.1f} | "
                     f"{mt['wall_time']:.1f} | {100 * extra:.1f} % | {th or '-'} | "
                     f"{f'{ratio:.0f}' if ratio else '-'} |")
        rows.append(f"{r['method']},{r['dofs']},{mt['steps']},{mt['cpu_time']:.3f},"
                    f"{mt['wall_time']:.3f},{extra:.4f},{th or ''},{ratio or ''}")
    t42 = out / "cpu_times.md"
    t42.write_text("Table 4.2 form (CPU seconds; thesis: AMD Athlon 1.2 GHz, 1000 steps of 0.02 s; "
                   "ratio: thesis time scaled to our number of steps / our CPU time)\n\n"
                   + "\n".join(lines) + "\n")
    (out / "cpu_times.csv").write_text("\n".join(rows) + "\n")
    lines = ["| method | crest peak frequency [Hz] | crest PGA [g] | crest PSA peak [g] | "
             "thesis peak [Hz] | thesis 'PGA - CC' [g] |", "|---|---|---|---|---|---|",
             "| recorded | - | - | - | {} | {} |".format(*THESIS_T43["recorded"])]
    rows = ["method,crest_peak_frequency_hz,crest_pga_g,crest_psa_peak_g,thesis_peak_hz,"
            "thesis_pga_g"]
    for r in runs:
        mt = r["metrics"]
        th = THESIS_T43.get(_thesis_key(r["method"]), ("-", "-"))
        lines.append(f"| {r['method']} | {mt['crest_peak_frequency']:.2f} | {mt['crest_pga']:.3f} "
                     f"| {mt['crest_psa_peak']:.3f} | {th[0]} | {th[1]} |")
        rows.append(f"{r['method']},{mt['crest_peak_frequency']:.4f},{mt['crest_pga']:.5f},"
                    f"{mt['crest_psa_peak']:.5f},{th[0]},{th[1]}")
    t43 = out / "table43.md"
    t43.write_text("Table 4.3 form (5 %-damped spectra of the absolute crest acceleration)\n\n"
                   + "\n".join(lines) + "\n")
    (out / "table43.csv").write_text("\n".join(rows) + "\n")
    return [t42, t43, out / "cpu_times.csv", out / "table43.csv"]


def save_final_state(out: Path, r: dict) -> Path:
    """Final committed state (U, V, A, sigma) of a method as .npz (restart comparisons)."""
    path = out / f"final_state_{r['method']}.npz"
    st = r["state"]
    np.savez(path, t=st.t, U=st.U, V=st.V, A=st.A, sigma=st.sigma)
    return path


# ## The scene entry point


def run(p: Parameters, method: str, settings: Any, out: Path | None) -> dict[str, Any]:
    """Run ``methods`` (or ``method``) and write the outputs; the DESIGN.md result dict."""
    from dolfinx_meshfree.spaces import RBF_DEFAULT_KERNEL, all_methods

    methods = list(p.methods) or [method]
    bad = [m for m in methods if m not in all_methods() or m.startswith("fem-p")]
    if bad:
        raise InputError(f"methods={','.join(bad)}: use fem-q1, fem-q2 or meshfree methods "
                         "(the dam mesh is quadrilateral)")
    if p.restart and len(methods) > 1:
        raise InputError("restart continues one method; give a single --method")
    t0 = time.perf_counter()
    tm = mesh(p)
    runs = []
    for m in methods:
        s_m = settings
        if m in RBF_DEFAULT_KERNEL and settings.kernel == MESHFREE_DEFAULTS["kernel"]:
            s_m = dataclasses.replace(settings, kernel=RBF_DEFAULT_KERNEL[m])
        elif m not in RBF_DEFAULT_KERNEL and settings.kernel == RBF_DEFAULT_KERNEL.get(method):
            # the registry gave --method's RBF default to all: EFGM/RKPM keep the quartic
            s_m = dataclasses.replace(settings, kernel=MESHFREE_DEFAULTS["kernel"])
        runs.append(run_method(p, m, s_m, out, tm))
    if out is not None:
        write_outputs(out, runs, p)
        for r in runs:
            save_final_state(out, r)
    main = runs[0]
    keys = ("crest_settlement", "dm_horizontal", "crest_peak_frequency", "crest_pga", "cpu_time")
    metrics = dict(main["metrics"])
    if len(runs) > 1:
        metrics["per_method"] = {r["method"]: {k: r["metrics"][k] for k in keys + (
            "wall_time", "crest_psa_peak", "crest_amplification", "peak_memory_mb", "finite",
            "steps", "newton_iterations")} for r in runs}
    timings = dict(main["timings"])
    timings.update({"neighbors": None, "assembly": None, "solve": timings.get("steps"),
                    "total": time.perf_counter() - t0})
    return {"dofs": main["dofs"], "errors": None, "metrics": metrics, "timings": timings}

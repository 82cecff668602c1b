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
# - run the seismic response (finite strain, hypoelastic Jaumann, drained, rigid base, Newmark
#   average acceleration) with FEM or a meshfree space through the one u-p driver,
# - write the thesis's outputs: crest settlement / DM horizontal displacement histories,
#   crest and base accelerations, 5 %-damped response spectra and the crest peak frequency
#   (Table 4.3 form), the final displacement field (arrows, PNG; XDMF) and a CPU-time table
#   (Table 4.2 form), with checkpoint / restart.
#
# **What is solved.** Plane strain on the reference section $\Omega_0$, displacement $u$
# relative to the rigid base, total Lagrangian, drained single phase (thesis L11333-11338):
#
# $$ \int_{\Omega_0} \rho\,(\ddot u + a_b(t) - g)\cdot\hat u + P' : \nabla_0 \hat u = 0,
#    \qquad u = 0 \text{ on the base}, $$
#
# with $a_b(t)$ the base acceleration (the record, horizontal and/or vertical; the thesis put
# the same INCM record on both), $P' = J\sigma' F^{-T}$ from the incremental hypoelastic
# update of the chosen rate (`rate=hughes-winget` by default; the thesis's `rate=jaumann` is
# available: the dam's rotations are small, so the pre-stress amplification of the explicit
# Jaumann rotation under large rotation, stress_update.py, does not arise, but the measured 20 s
# Hujeux FEM run with Jaumann stops with NewtonDivergence near t = 5 s and the Hughes-Winget one
# (mid-step, second-order, exactly rotating) runs to the end, docs/infiernillo.md) and the zone's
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
# **Assumptions** (see docs/infiernillo.md): one mixture density for the whole section (the
# driver's BiotParameters takes one rho; the area-weighted mean of the zone densities of
# data/infiernillo_materials.toml, 2000-2050 kg/m^3), the synthetic INCM stand-in of
# seismic.py unless `record=<path>` is given, Rayleigh damping of 2 % at 2 and 6 Hz
# (`rayleigh=0,0` for none, the thesis's unstated choice: without it the crest node rattles).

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
    ] = "hughes-winget"  # thesis: jaumann (measured: the 20 s Hujeux run diverges at 5 s with it)
    drainage: Literal["drained", "coupled"] = "drained"
    base: Literal["rigid", "compliant"] = "rigid"
    reservoir: bool = False  # hydrostatic water load on the upstream face (construction + run)
    reservoir_level: float = 134.0  # water height above the base [m] (NAMO ~El. 169 - 35)
    lifts: int = 10  # construction layers
    soft: float = 1.0e-6  # stiffness factor of not-yet-placed layers
    p_floor: float = 50.0e3  # |p'| floor of the construction moduli [Pa]
    # Rayleigh (alpha [1/s], beta [s]): 2 % at 2 and 6 Hz (el-infiernillo.md §6 suggests 1-2 %
    # if the undamped run is noisy: it is, the crest node rattles to 6 g in 2 s; thesis: none)
    rayleigh: tuple[float, ...] = (0.377, 7.96e-4)
    newton: Literal["full", "modified"] = "full"  # thesis: modified (L10467); it diverges here
    tol: float = 3.0e-3  # relative Newton tolerance (increments, residuals): above the Hujeux
    # sub-stepping noise floor (2e-5 to 8e-4 of the first residual of a step, measured)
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
        if self.drainage == "coupled":
            raise InputError(
                "drainage=coupled is not available yet: the u-p driver takes one mobility and one "
                "density for the whole mesh (BiotParameters), and the undrained-prone core needs "
                "per-zone permeabilities (1e-9 m/s core, 1e-2 m/s rockfill); use drainage=drained"
            )
        if self.base == "compliant":
            raise InputError(
                "base=compliant (Lysmer-Kuhlemeyer base with an incident-wave traction) is not "
                "available yet: it needs the static base reaction as a load, which the driver "
                "cannot take; use base=rigid (the thesis's choice)"
            )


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


def mean_density(tm: Any, quad: Any, zq: npt.NDArray[np.int64]) -> float:
    """Area-weighted mean of the zone densities [kg/m^3] (the driver takes one rho)."""
    rho_z = np.array([zone_data()["zones"][z]["density"] for z in ZONES])
    return float(np.sum(quad.w * rho_z[zq]) / np.sum(quad.w))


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


def construct(
    p: Parameters, tm: Any, space: Any, quad: Any, op: Any, laws: dict, zq: npt.NDArray[np.int64],
    rho: float,
) -> tuple[Array, dict[str, float]]:
    """Initial effective stress (nq, 3, 3) [Pa] of the built dam and construction diagnostics.

    See the module text for the scheme. The base is fixed (strong: ``space`` must be
    interpolating, as all the thesis's methods are).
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
    stages = list(range(p.lifts)) + (["reservoir"] if p.reservoir else [])
    for k in stages:
        active = np.ones(nq, bool) if k == "reservoir" else layer <= k
        pm = np.maximum(-np.trace(sigma, axis1=1, axis2=2) / 3.0, p.p_floor)
        fac = (pm / pref) ** n * np.where(active, 1.0, p.soft)
        C = _isotropic(Kref * fac, Gref * fac)
        a = np.zeros((nq, d, 1 + d, d, 1 + d))
        a[:, :, 1:, :, 1:] = C[:, :d, :d, :d, :d]
        Kmat = assemble_matrix(op, op, a, pattern)
        if k == "reservoir":
            fq = facet_quadrature(tm.mesh, tm.facets("upstream_face"), 3)
            F = facet_load(space.operators(fq), _water_traction(p)(fq.x, fq.normal))
        else:
            f = np.zeros((nq, d, 1 + d))
            f[:, :, 0] = rho * gvec[None, :] * (layer == k)[:, None]
            F = assemble_vector(op, f)
        du = np.zeros(op.n * d)
        du[free] = spla.spsolve(Kmat[free][:, free].tocsc(), F[free])
        _, gu = op.interpolate(du.reshape(-1, d))
        eps = np.zeros((nq, 3, 3))
        eps[:, :d, :d] = 0.5 * (gu + np.swapaxes(gu, 1, 2))
        sigma = sigma + np.einsum("qijkl,qkl->qij", C, eps)
    # equilibrium of the summed stresses with the weight (and water) on the free DOFs
    f = np.zeros((nq, d, 1 + d))
    f[:, :, 0] = -rho * gvec[None, :]
    f[:, :, 1:] = sigma[:, :d, :d]
    R = assemble_vector(op, f)
    f_w = np.zeros((nq, d, 1 + d))
    f_w[:, :, 0] = -rho * gvec[None, :]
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


# ## Seismic input


def base_record(p: Parameters):
    """The input record (seismic.Record in m/s^2)."""
    from dolfinx_meshfree import seismic

    if p.record == "synthetic":
        return seismic.shipped_record()
    return seismic.load_record(p.record, p.record_unit, dt=None)


def base_acceleration(p: Parameters, rec: Any):
    """a_b(t) (2,) [m/s^2]: the record on the chosen components (zero after its end)."""
    comp = {"horizontal": (1.0, 0.0), "vertical": (0.0, 1.0), "both": (1.0, 1.0)}[p.component]
    c = np.array(comp)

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
    from dolfinx_meshfree.meshing.infiernillo import locate_vertices, monitoring_points
    from dolfinx_meshfree.physics.biot import BiotParameters
    from dolfinx_meshfree.quadrature import cell_quadrature
    from dolfinx_meshfree.solvers import dynamic as dyn
    from dolfinx_meshfree.solvers.boundary import Displacement, Traction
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
    qdeg = p.quad_degree or (2 if method == "fem-q1" else 4)
    quad = cell_quadrature(tm.mesh, qdeg)
    op = space.operators(quad)
    timings["shape_functions"] = time.perf_counter() - t0
    zq = zone_of_points(tm, quad.cell)
    laws = zone_laws(p)
    from dolfinx_meshfree.materials.zoned import Zoned

    rho = mean_density(tm, quad, zq)
    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    if p.restart:
        state0, sigma0, times_done, records, info = load_checkpoint(p.restart, p, method)
    else:
        sigma0, info = construct(p, tm, space, quad, op, laws, zq, rho)
        state0, times_done, records = None, [], []
    zq = zq.copy()
    if p.law == "hujeux":
        tens = tension_points(sigma0)
        zq[tens] = len(ZONES)
        info["tension_points"] = int(tens.sum())
        laws = {**laws, "tension-cap": zone_laws(dataclasses.replace(p, law="elastic"))["rockfill"]}
    law = Zoned(laws, zq)
    pts = monitoring_points(dm="crest") if p.dm == "crest" else monitoring_points(dm="face")
    node = locate_vertices(space.node_coordinates(), pts)
    rec = base_record(p)
    ab = base_acceleration(p, rec)
    zero = lambda X, t: np.zeros((len(X), 2))  # noqa: E731
    tractions = [Traction("upstream_face", _water_traction(p))] if p.reservoir else []
    model = dyn.Model(
        tm, space, law, BiotParameters(rho=rho, gravity=(0.0, -G_STD)),
        displacements=[Displacement("base", (0, 1), zero)], tractions=tractions, sigma0=sigma0,
    )
    options = dyn.Options(
        mode="dynamic", rate=p.rate, newton=p.newton, tol_increment=p.tol, tol_residual=p.tol,
        atol=p.tol,  # floor relative to the run-wide residual scale (Hujeux sub-step noise)
        max_iterations=p.max_iterations, line_search=p.line_search,
        quad_degree=qdeg, dirichlet="strong", rayleigh=tuple(p.rayleigh), base_acceleration=ab,
    )
    if state0 is None:  # U = 0 on the built dam, construction stress, consistent radii
        law_state, info_ls = initial_law_state(law, sigma0)
        info.update(info_ls)
        nq, z = quad.size, np.zeros((space.n, 2))
        state0 = dyn.State(0.0, z.copy(), z.copy(), z.copy(), np.zeros(0), np.zeros(0), sigma0,
                           law_state, np.zeros((nq, 2, 2)))
    timings["construction"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    s = dyn.setup(model, options)
    timings["setup"] = time.perf_counter() - t0
    ic, idm = node["CC"], node["DM"]

    def record(state: Any, _s: Any) -> Array:
        return np.concatenate([state.U[ic], state.U[idm], state.A[ic], state.A[idm]])

    n_steps = int(round(p.duration / p.dt))
    t_all = p.dt * np.arange(1, n_steps + 1)
    t_end = p.stop or p.duration
    t_start = state0.t if state0 is not None else 0.0
    segments = []
    if p.checkpoint > 0 and t_start < p.checkpoint < t_end:
        segments = [p.checkpoint, t_end]
    else:
        segments = [t_end]
    state = state0
    iterations = 0
    t0 = time.perf_counter()
    for seg_end in segments:
        ts = t_all[(t_all > state.t + 1e-9 * p.dt) & (t_all <= seg_end + 1e-9 * p.dt)]
        res = dyn.simulate(model, options, ts, record=record, state=state, prepared=s)
        iterations += res.newton_iterations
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
    h = np.asarray(records)  # (nt, 8): U_CC, U_DM, A_CC, A_DM (relative to the base)
    a_b = np.array([ab(t) for t in times])
    a_cc = h[:, 4:6] + a_b
    hist = {
        "t": times, "ab_x": a_b[:, 0], "ab_y": a_b[:, 1],
        "cc_ux": h[:, 0], "cc_uy": h[:, 1], "dm_ux": h[:, 2], "dm_uy": h[:, 3],
        "cc_ax": a_cc[:, 0], "cc_ay": a_cc[:, 1],
        "dm_ax": h[:, 6] + a_b[:, 0], "dm_ay": h[:, 7] + a_b[:, 1],
    }  # fmt: skip
    metrics = _metrics(p, hist, rec)
    metrics.update(info)
    metrics["cpu_time"] = cpu
    metrics["wall_time"] = timings["total"]
    metrics["newton_iterations"] = iterations
    metrics["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    metrics["density"] = rho
    metrics["steps"] = int(len(times) - 1)
    return {
        "method": method, "tm": tm, "space": space, "state": state, "history": hist,
        "metrics": metrics, "timings": timings, "dofs": int(state.U.size),
        "nodes": {k: space.node_coordinates()[v].tolist() for k, v in node.items()},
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
    return {
        "crest_settlement": float(-hist["cc_uy"][-1]),  # [m], positive downward
        "dm_horizontal": float(hist["dm_ux"][-1]),  # [m], positive downstream
        "crest_horizontal": float(hist["cc_ux"][-1]),
        "crest_peak_frequency": peak_frequency(sp["f"], crest, band=(0.2, 15.0)),
        "base_peak_frequency": peak_frequency(sp["f"], base, band=(0.2, 15.0)),
        "crest_pga": pga / G_STD,  # [g]
        "base_pga": pga_base / G_STD,
        "crest_amplification": pga / pga_base if pga_base > 0 else None,
        "crest_psa_peak": float(np.max(crest)),  # [g], the likely reading of Table 4.3's "PGA"
        "finite": bool(all(np.all(np.isfinite(v)) for v in hist.values())),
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
                   header="t [s], a_base_x, a_base_y [m/s^2], CC ux, uy, DM ux, uy [m], CC ax, ay,"
                   " DM ax, ay (absolute) [m/s^2]; columns: " + ",".join(keys), comments="# ")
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
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True, constrained_layout=True)
    ax[0].plot(h["t"], h["cc_uy"] * 100, label="CC vertical (settlement < 0)")
    ax[0].plot(h["t"], h["dm_uy"] * 100, label="DM vertical")
    ax[0].set(ylabel="u_y [cm]", title=f"El Infiernillo, {m}: displacements relative to the base")
    ax[1].plot(h["t"], h["cc_ux"] * 100, label="CC horizontal")
    ax[1].plot(h["t"], h["dm_ux"] * 100, label="DM horizontal (+ downstream)")
    ax[1].set(ylabel="u_x [cm]")
    ax[2].plot(h["t"], h["cc_ax"] / G_STD, lw=0.7, label="crest CC, horizontal (absolute)")
    ax[2].plot(h["t"], h["ab_x"] / G_STD, lw=0.7, label="base input, horizontal")
    ax[2].set(xlabel="t [s]", ylabel="a [g]")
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
            "wall_time", "crest_psa_peak", "crest_amplification", "peak_memory_mb")} for r in runs}
    timings = dict(main["timings"])
    timings.update({"neighbors": None, "assembly": None, "solve": timings.get("steps"),
                    "total": time.perf_counter() - t0})
    return {"dofs": main["dofs"], "errors": None, "metrics": metrics, "timings": timings}

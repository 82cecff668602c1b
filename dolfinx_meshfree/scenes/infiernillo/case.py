"""El Infiernillo case data: parameters, zones, water, seismic input (thesis §4.4).

The data of the dam, and nothing that solves: the ``--set`` keys (:class:`Parameters`), the
meshed maximum section and its four zones (``data/infiernillo_materials.toml``: densities,
porosities, hydraulic conductivities, Table 4.1's Hujeux sets), the reservoir and the
phreatic surface of a coupled run, the input record at the rigid base or as an outcrop wave
on the compliant base. docs/infiernillo.md states and measures each assumption;
demos/demo_infiernillo.py tells the whole story.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = [
    "G_STD",
    "MESHFREE_DEFAULTS",
    "NAME",
    "REQUIRED_GROUPS",
    "SUMMARY",
    "THESIS_CPU",
    "THESIS_T43",
    "ZONES",
    "Parameters",
    "area_mean",
    "base_acceleration",
    "base_record",
    "base_velocity",
    "core_top",
    "hydraulic_fields",
    "initial_pore_pressure",
    "input_components",
    "inside_polygon",
    "mesh",
    "phreatic_level",
    "rock_boundary",
    "water_traction",
    "zone_data",
    "zone_field",
    "zone_laws",
    "zone_of_points",
]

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
    law_integration: Literal["explicit", "implicit"] = "explicit"  # Hujeux: sub-steps | Euler
    hujeux_reversal: Literal["now", "lagged"] = "now"  # implicit: reversal in the step | at commit
    hujeux_returns: Literal["now", "lagged"] = "now"  # implicit: return to monotonic: idem
    hujeux_substeps: Literal["update", "step"] = "update"  # implicit: sub-steps per update | step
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
    # Rayleigh (alpha [1/s], beta [s]): 2 % at 2 and 6 Hz (docs/infiernillo.md, damping: 1-2 %
    # if the undamped run is noisy: it is, the crest node rattles to 6 g in 2 s; thesis: none)
    rayleigh: tuple[float, ...] = (0.377, 7.96e-4)
    newton: Literal["full", "modified"] = "full"  # thesis: modified (L10467); it diverges here
    integrator: Literal["newmark", "generalized-alpha", "hht"] = "newmark"  # see docs/ (time)
    rho_inf: float = 1.0  # generalized-alpha: 0..1, hht: 0.5..1 (ignored by newmark)
    mass: Literal["consistent", "lumped", "lumped-hrz"] = "consistent"  # solvers.mass
    tol: float = 1.0e-2  # relative Newton tolerance (increments; residuals against ||M g||, the
    # loads and the step's own first residual: solvers.newton.newton_step), loose until the implicit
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
    output_interval: float = 0.0  # ParaView time series every this many s (0: none)
    ocr: float = 1.0  # Hujeux start: over-consolidation ratio on p_c (1: on the surfaces)

    def check(self) -> None:
        """Validate values (InputError names the key and the fix)."""
        from dolfinx_meshfree.solvers.newmark import make_scheme

        make_scheme(self.integrator, self.rho_inf)  # the integrator's own rho_inf range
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
        if not (np.isfinite(self.ocr) and self.ocr >= 1):
            raise InputError(f"ocr={self.ocr}: give an over-consolidation ratio >= 1 [-] "
                             "(1: every Hujeux mechanism starts on its surface)")
        if not (np.isfinite(self.record_scale) and self.record_scale >= 0):
            raise InputError(f"record_scale={self.record_scale}: give a factor >= 0 (0: no input)")
        if not (self.rock_density > 0 and self.rock_vs > 0 and self.rock_vp > self.rock_vs):
            raise InputError(
                f"rock_density={self.rock_density}, rock_vs={self.rock_vs}, rock_vp="
                f"{self.rock_vp}: need density > 0 [kg/m^3] and 0 < vs < vp [m/s]"
            )
        if self.reservoir and not 0 < self.reservoir_level < core_top():
            raise InputError(f"reservoir_level={self.reservoir_level}: give a water height in "
                             "(0, 143) m above the base (below the top of the core)")


def core_top() -> float:
    """Height [m] of the top of the core above the base (the reservoir must stay below)."""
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
                                     tangent=p.hujeux_tangent, integration=p.law_integration,
                                     reversal=p.hujeux_reversal, returns=p.hujeux_returns,
                                     substeps=p.hujeux_substeps)
            f = p.stiffness_unit / 1.0e6  # the toml files hold the 1 MPa reading
            laws[z] = dataclasses.replace(law, k=law.k * f, g=law.g * f)
    return laws


# ## Water: reservoir traction, phreatic surface, pore pressure (drainage=coupled)


def water_traction(p: Parameters, rho_w: float = 1000.0):
    """Total traction -p_w N of the reservoir on the upstream face, p_w = rho_w g (h_w - y)+."""

    def value(X: Array, N: Array, t: float = 0.0) -> Array:
        pw = rho_w * G_STD * np.maximum(p.reservoir_level - X[:, 1], 0.0)
        return -pw[:, None] * N

    return value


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


def inside_polygon(xy: Array, poly: Array, tol: float = 1e-6) -> npt.NDArray[np.bool_]:
    """Points (n, 2) inside or on a convex counter-clockwise polygon (m, 2)."""
    inside = np.ones(len(xy), bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        e = b - a
        cross = e[0] * (xy[:, 1] - a[1]) - e[1] * (xy[:, 0] - a[0])
        inside &= cross >= -tol * np.linalg.norm(e)
    return inside


# ## Seismic input


def base_record(p: Parameters):
    """The input record (seismic.Record in m/s^2)."""
    from dolfinx_meshfree import seismic

    if p.record == "synthetic":
        return seismic.shipped_record()
    return seismic.load_record(p.record, p.record_unit, dt=None)


def input_components(p: Parameters) -> Array:
    """Factor (2,) on the record per direction (x, y): ``component`` times ``record_scale``."""
    comp = {"horizontal": (1.0, 0.0), "vertical": (0.0, 1.0), "both": (1.0, 1.0)}[p.component]
    return p.record_scale * np.array(comp)


def base_acceleration(p: Parameters, rec: Any):
    """a_b(t) (2,) [m/s^2]: the record x record_scale on the chosen components (0 after it)."""
    c = input_components(p)

    def ab(t: float) -> Array:
        return c * float(np.interp(t, rec.t - rec.t[0], rec.a, right=0.0))

    return ab


# ## Compliant base (base=compliant)


def base_velocity(p: Parameters, rec: Any):
    """v_out(t) (2,) [m/s]: the outcrop velocity of the record (exact for piecewise-linear a)."""
    from dolfinx_meshfree import seismic

    c = input_components(p)
    v, _ = seismic.integrate(rec)
    t_rec = rec.t - rec.t[0]

    def vout(t: float) -> Array:
        return c * float(np.interp(t, t_rec, v, right=float(v[-1])))

    return vout


def rock_boundary(p: Parameters):
    """The Lysmer-Kuhlemeyer dashpots of the foundation rock on ``base``."""
    from dolfinx_meshfree.solvers.boundary import Absorbing

    return Absorbing("base", p.rock_density, p.rock_vp, p.rock_vs)


# ---
# jupytext:
#   text_representation:
#     extension: .py
#     format_name: light
# ---

"""Drained soil mass under a strip footing: dynamic surface load, or bearing capacity."""

# # Strip footing on a drained Drucker-Prager mass (thesis §4.3.2)
#
# This scene illustrates how to:
# - run the single-phase dynamic model with the Drucker-Prager law on any FE or meshfree space
#   (Newmark beta = 1/4, gamma = 1/2, dt = 0.05 s), small or finite strain;
# - record displacement histories at two monitoring points, A (surface, centre of the load)
#   and B (surface, edge of the load), for the thesis's weight-function sensitivity study;
# - check the plastic solution against Prandtl's bearing capacity (``analysis=bearing``).
#
# Thesis data: associated Drucker-Prager, phi = 33 deg, c = 0, E = 1170 kPa, nu = 0.3,
# rho = 2000 kg/m^3, no body force, rigid base, 1.5 m quadrilaterals with 2 x 2 Gauss points,
# radial supports of radius >= 2, linear basis. The geometry and the load are only in the
# thesis's Fig. 4.21, so we choose and document: a 24 m x 12 m mass (rollers on the sides,
# fixed base), a centred strip of width B = 3 m loaded by a uniform pressure ``load`` [kPa]
# (default 20 kPa) applied as a step at t = 0+ and held for ``t_end`` = 2 s; A = (0, 12),
# B = (1.5, 12). The cone is matched to Mohr-Coulomb in plane strain.
#
# ``analysis=bearing`` pushes a rigid smooth footing (u_y prescribed on |x| <= B/2, u_x free)
# statically to ``settlement`` in ``steps`` increments in a weightless soil and compares the
# peak mean footing pressure with Prandtl's q_u = c N_c, N_c = (N_q - 1) cot(phi),
# N_q = exp(pi tan phi) tan^2(pi/4 + phi/2) (smooth footing): metric ``bearing_error``.

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.io.output import write_csv
from dolfinx_meshfree.meshing import build, builders
from dolfinx_meshfree.params import spec
from dolfinx_meshfree.physics.biot import BiotParameters
from dolfinx_meshfree.solvers.boundary import Displacement, Traction
from dolfinx_meshfree.solvers.dynamic import Model, Options, simulate
from dolfinx_meshfree.solvers.newmark import make_scheme

NAME = "footing"
SUMMARY = (
    "strip footing on Drucker-Prager soil, dynamic load or Prandtl bearing (§4.3.2); load in kPa"
)
REQUIRED_GROUPS = ("domain", "bottom", "left", "right", "footing", "surface")
#: A settlement deeper than the soil mass is a mechanism, not a result (scenes.check_plausible).
PLAUSIBILITY = {
    "size": "depth", "load": "load",
    "metrics": ("uA_y_min", "uB_y_min", "uA_y_final", "uB_x_final"),
    "hint": " or raise c, phi or E",
}


@dataclass(frozen=True)
class Parameters:
    """Scene parameters (``--set`` keys), SI unless stated."""

    analysis: Literal["dynamic", "bearing"] = spec(
        "dynamic", "-", "", "dynamic strip load, or imposed settlement against Prandtl")
    width: float = spec(24.0, "m", "(0, 1e5]", "width of the soil mass")
    depth: float = spec(12.0, "m", "(0, 1e5]", "depth of the soil mass")
    footing_width: float = spec(3.0, "m", "(0, 1e5]", "footing width B (< width)")
    mesh_size: float = spec(1.5, "m", "(0, inf)", "element size (thesis: 1.5 m)")
    cell: Literal["triangle", "quadrilateral"] = "quadrilateral"
    E: float = 1.17e6  # [Pa]
    nu: float = 0.3
    rho: float = 2000.0  # [kg/m^3]
    phi: float = spec(33.0, "deg", "[0, 90)", "friction angle")
    c: float = spec(0.0, "Pa", "[0, 1e12]", "cohesion")
    psi: float = spec(-1.0, "deg", "-1 or [0, 90)", "dilatancy angle (-1: associated, psi = phi)")
    law: Literal["drucker-prager", "elastic"] = spec(
        "drucker-prager", "-", "", "constitutive law of the soil")
    load: float = spec(20.0, "kPa", "[-1e7, 1e7]", "footing pressure (dynamic analysis)")
    t_end: float = 2.0  # [s]
    dt: float = 0.05  # [s]
    # time scheme (docs/time-integration.md); rho_inf: spectral radius at infinite frequency
    integrator: Literal["newmark", "generalized-alpha", "hht"] = "newmark"
    rho_inf: float = 1.0  # generalized-alpha: 0..1, hht: 0.5..1 (ignored by newmark)
    beta: float = 0.25  # Newmark beta (integrator=newmark only)
    gamma: float = 0.5  # Newmark gamma (integrator=newmark only)
    tol: float = 1.0e-8  # Newton tolerance, residual and increment (solvers.newton.newton_step)
    settlement: float = spec(0.05, "m", "(0, 1e3]", "imposed footing settlement (bearing analysis)")
    steps: int = spec(20, "-", "[1, 1e6]", "load steps (bearing analysis)")
    strain: Literal["small", "finite"] = "small"
    rate: str = "jaumann"
    newton: Literal["full", "modified"] = "full"
    quad_degree: int = spec(0, "-", "0 or [1, 30]", "Gauss degree (0: 2 x FE degree; meshfree 2)")
    dirichlet: Literal["auto", "strong", "nitsche", "penalty"] = "auto"
    nitsche_alpha: float = 100.0

    def check(self) -> None:
        """Validate values."""
        if not (self.E > 0 and -1 < self.nu < 0.5 and 0 <= self.phi < 90 and self.c >= 0):
            raise InputError("footing: need E > 0, -1 < nu < 0.5, 0 <= phi < 90, c >= 0")
        if self.analysis == "bearing" and self.c <= 0:
            raise InputError("analysis=bearing needs cohesion c > 0 (a weightless soil with "
                             "c = 0 has no bearing capacity): e.g. --set c=10e3")
        if self.dt <= 0 or self.t_end <= 0 or self.steps < 1 or self.settlement <= 0:
            raise InputError("dt, t_end, settlement > 0 and steps >= 1 are required")


def mesh(p: Parameters, msh_path=None):
    """Structured mass with the footing strip and the points A, B as vertices."""
    return build(builders.footing, width=p.width, depth=p.depth, footing_width=p.footing_width,
                 mesh_size=p.mesh_size, cell=p.cell, msh_path=msh_path)


def prandtl_capacity(c: float, phi_deg: float) -> float:
    """Prandtl's q_u = c N_c for a smooth strip on a weightless c-phi soil [Pa]."""
    phi = np.radians(phi_deg)
    if phi == 0:
        return (2 + np.pi) * c
    Nq = np.exp(np.pi * np.tan(phi)) * np.tan(np.pi / 4 + phi / 2) ** 2
    return float(c * (Nq - 1) / np.tan(phi))


def make_law(p: Parameters):
    """Drucker-Prager (plane-strain matched) or its elastic part."""
    from dolfinx_meshfree.materials import DruckerPrager, Hooke

    if p.law == "elastic":
        return Hooke(p.E, p.nu)
    return DruckerPrager(p.E, p.nu, p.phi, p.c, None if p.psi < 0 else p.psi)


def solve(p: Parameters, method: str, settings, out=None) -> tuple[dict, dict]:
    """Run the scene; (JSON dict, history)."""
    from dolfinx_meshfree.integration import located_quadrature
    from dolfinx_meshfree.spaces import make_space, quadrature_degree

    t_all = time.perf_counter()
    t0 = time.perf_counter()
    tm = mesh(p)
    tm.require(REQUIRED_GROUPS)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    su = make_space(method, tm.mesh, settings)
    t_space = time.perf_counter() - t0
    pts = np.array([[0.0, p.depth], [p.footing_width / 2, p.depth]])
    op_pts = su.operators(located_quadrature(tm.mesh, pts))
    supports = [
        Displacement("bottom", (0, 1), lambda X, t: np.zeros((len(X), 2))),
        Displacement("left", (0,), lambda X, t: np.zeros((len(X), 2))),
        Displacement("right", (0,), lambda X, t: np.zeros((len(X), 2))),
    ]
    if p.analysis == "dynamic":
        q = p.load * 1e3
        loads = [Traction("footing", lambda X, N, t: np.tile([0.0, -q], (len(X), 1)))]
        times = p.dt * np.arange(1, int(round(p.t_end / p.dt)) + 1)
        bcs = supports
        mode = "dynamic"
    else:
        loads = []
        delta = p.settlement
        t_load = 1.0
        bcs = [*supports, Displacement(
            "footing", (1,), lambda X, t: np.tile([0.0, -delta * t / t_load], (len(X), 1)))]
        times = np.linspace(t_load / p.steps, t_load, p.steps)
        mode = "static"
    model = Model(tm, su, make_law(p), BiotParameters(rho=p.rho, gravity=(0.0, 0.0)),
                  displacements=bcs, tractions=loads)
    opt = Options(
        mode=mode, rate="small" if p.strain == "small" else p.rate,
        scheme=make_scheme(p.integrator, p.rho_inf, p.beta, p.gamma), newton=p.newton,
        tol_residual=p.tol, tol_increment=p.tol,
        quad_degree=quadrature_degree(method, p.quad_degree, meshfree=2),  # thesis: 2x2 Gauss
        dirichlet=p.dirichlet, nitsche_alpha=p.nitsche_alpha, max_halvings=8,
    )
    footing_force = None
    if p.analysis == "bearing":
        from dolfinx_meshfree.assembly import assemble_vector

        footing_nodes = _footing_nodes(tm, su)

        def footing_force(state, s):
            f = np.zeros((s.quad.size, 2, 3))
            f[:, :, 1:] = state.sigma[:, :2, :2]  # small strain: P' = sigma'
            R = assemble_vector(s.opu, f).reshape(-1, 2)
            return -R[footing_nodes, 1].sum()  # reaction on the footing [N/m]

    def record(state, s):
        u = op_pts.interpolate(state.U)[0]  # (2 points, 2 components)
        force = footing_force(state, s) if footing_force else np.nan
        return u.ravel().tolist() + [force]

    res = simulate(model, opt, times, record=record)
    t = np.array(res.times)
    rec = np.array(res.records)  # columns uA_x, uA_y, uB_x, uB_y, force
    metrics = {
        "uA_y_min": float(rec[:, 1].min()), "uB_y_min": float(rec[:, 3].min()),
        "uA_y_final": float(rec[-1, 1]), "uB_x_final": float(rec[-1, 2]),
        "steps": len(res.iterations), **res.newton_metrics(),
    }
    if p.analysis == "bearing":
        q_peak = float(np.nanmax(rec[:, 4])) / p.footing_width
        q_p = prandtl_capacity(p.c, p.phi)
        metrics.update({"bearing_capacity": q_peak, "prandtl_capacity": q_p,
                        "bearing_error": abs(q_peak / q_p - 1.0)})
    if out is not None:
        _plot(p, method, t, rec, out)
        _write_csv(out / f"footing_{method}_{p.analysis}_{p.strain}.csv", t, rec)
    timings = {
        "mesh": t_mesh, "neighbors": None,
        "shape_functions": t_space + res.timings.get("shape_functions", 0.0),
        "assembly": res.timings.get("assembly_setup"), "solve": res.timings.get("steps"),
        "total": time.perf_counter() - t_all,
    }
    result = {"dofs": int(2 * su.n), "errors": None, "metrics": metrics, "timings": timings}
    return result, {"t": t, "records": rec, "state": res.state}


def _footing_nodes(tm, space):
    from dolfinx_meshfree._host import dolfinx
    from dolfinx_meshfree.spaces import FESpace

    fdim = tm.mesh.topology.dim - 1
    if isinstance(space, FESpace):
        return dolfinx.fem.locate_dofs_topological(space.V, fdim, tm.facets("footing"))
    raise InputError("analysis=bearing measures the reaction at interpolating FE nodes: use "
                     "--method fem-p1|fem-p2|fem-q1|fem-q2")


def _write_csv(path, t, rec):
    header = ("t", "uA_x", "uA_y", "uB_x", "uB_y", "footing_force")
    write_csv(path, np.c_[t, rec], header=header, fmt="%.18e")


def _plot(p, method, t, rec, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    if p.analysis == "bearing":
        ax.plot(-rec[:, 1] * 1e3, rec[:, 4] / p.footing_width / 1e3, "o-", ms=3, label=method)
        ax.axhline(prandtl_capacity(p.c, p.phi) / 1e3, color="k", ls="--", label="Prandtl c N_c")
        ax.set(xlabel="footing settlement [mm]", ylabel="mean footing pressure [kPa]")
    else:
        for k, lab in ((1, "A: u_y"), (3, "B: u_y"), (2, "B: u_x")):
            ax.plot(t, rec[:, k] * 1e3, label=lab)
        ax.set(xlabel="t [s]", ylabel="displacement [mm]")
    ax.set_title(f"footing ({p.analysis}), {method}, {p.strain} strain")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / f"footing_{method}_{p.analysis}_{p.strain}.png", dpi=120)
    plt.close(fig)


def run(p: Parameters, method: str, settings, out):
    """Scene entry point for ``dolfinx-meshfree run footing``."""
    return solve(p, method, settings, out)[0]


# Kernel sweep of the thesis's Figs. 4.22-4.24 (small strain), each against FEM at A and B.
SWEEP = {
    "rpim": ("wendland-c2", "wendland-c4"),
    "efgm": ("spline2", "sinusoidal", "quartic", "gauss2"),
    "rkpm": ("spline2", "quartic", "gauss2"),
}


def sensitivity(out, params: Parameters | None = None, sweep=SWEEP, support: float = 2.0) -> dict:
    """Displacement histories at A and B per method and kernel, against fem-q1; PNG + dict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dolfinx_meshfree.meshfree import MeshfreeSettings

    p = params or Parameters()
    ref, href = solve(p, "fem-q1", None)
    rows = {"fem-q1": ref["metrics"]}
    fig, axes = plt.subplots(len(sweep), 2, figsize=(10, 2.8 * len(sweep)), sharex=True)
    axes = np.atleast_2d(axes)
    for k, (m, kernels) in enumerate(sweep.items()):
        for kernel in kernels:
            st = MeshfreeSettings(method=m, kernel=kernel, support=support)
            res, h = solve(p, m, st)
            rows[f"{m}-{kernel}"] = res["metrics"]
            for j, col in enumerate((1, 3)):
                axes[k, j].plot(h["t"], h["records"][:, col] * 1e3, lw=1, label=kernel)
        for j, (col, pt) in enumerate(((1, "A"), (3, "B"))):
            axes[k, j].plot(href["t"], href["records"][:, col] * 1e3, "k:", label="fem-q1")
            axes[k, j].set_title(f"{m}: u_y at {pt}", fontsize=9)
            axes[k, j].set_ylabel("mm")
            axes[k, j].legend(fontsize=7)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "footing_sensitivity.png", dpi=120)
    plt.close(fig)
    return rows


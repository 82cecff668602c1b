"""Meshfree settings and name tables: the leaf every meshfree module imports.

:class:`MeshfreeSettings` holds every parameter of a meshfree approximation (its fields are the
``--set`` keys); :data:`METHODS` and :data:`KERNELS` are the method and kernel names. This
module imports nothing of the package but its errors, so the method modules (``mls``, ``rk``,
``hpclouds``, ``rbf``, ``pim``, ``cpum``) and the kernels can take settings without importing
the dispatcher (``api``) that imports them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from dolfinx_meshfree.errors import InputError

__all__ = [
    "COMPACT_KERNELS", "KERNELS", "MESHFREE_SPECS", "METHODS", "WINDOW_KERNELS",
    "MeshfreeSettings",
]

#: Every meshfree method name (the CLI and API names, README.md).
METHODS: tuple[str, ...] = (
    "shepard",
    "dem",
    "efgm",
    "hpclouds",
    "sph",
    "rkpm",
    "mlsrk",
    "rki",
    "cpum",
    "pim",
    "rpim",
    "mlsrbf",
    "csrbf",
)


#: Every kernel name: the windows of ``kernels.py``, then the RBFs of ``kernels_rbf.py``.
KERNELS: tuple[str, ...] = (
    "gauss1",
    "gauss2",
    "conic",
    "sinusoidal",
    "spline1",
    "spline2",
    "quartic",
    "wendland-c0",
    "wendland-c2",
    "wendland-c4",
    "wendland-c6",
    "buhmann",
    "mq",
    "imq",
    "gaussian-rbf",
    "tps",
)

#: The window functions of ``kernels.py``.
WINDOW_KERNELS: tuple[str, ...] = KERNELS[:7]

#: Kernels with compact support on r < 1 (usable as MLS / RKM windows).
COMPACT_KERNELS: tuple[str, ...] = KERNELS[:12]


@dataclass(frozen=True)
class MeshfreeSettings:
    """Parameters of a meshfree approximation; every field is a ``--set`` key.

    Support size: node I has radius h_I = ``support`` * c_I, where c_I is the distance from
    x_I to its ``support_k``-th nearest other node (thesis (1.23) with h_max -> ``support``;
    the thesis takes the 2nd or 3rd nearest node).  ``radius`` > 0 gives instead one absolute
    radius for all nodes; ``radius_axes`` absolute per-axis radii for rectangular supports.
    With rectangular supports c_I is per axis (see ``neighbors.node_spacing``).
    ``neighbor_mode="nearest"`` then enlarges supports so that the ``nearest_count`` nearest
    nodes of every evaluation point see it (Ch. 2 strategy 2).
    """

    method: str = "rkpm"
    kernel: str = "spline2"
    support: float = 2.0
    support_shape: Literal["radial", "rectangular"] = "radial"
    basis_order: int = 1
    interpolating: bool = False  # Breitkopf modified weights (1.44) on all nodes
    derivatives: Literal["full", "fast"] = "full"  # EFGM (1.54)-(1.56) | LU (1.58)-(1.62)
    batch_size: int = 20000
    auto_enlarge: bool = False  # enlarge supports instead of raising SingularMomentError
    # --- supports and neighbours
    support_k: int = 3  # c_I = distance to the k-th nearest other node
    radius: float = 0.0  # > 0: absolute radius for all nodes (overrides support * c_I)
    radius_axes: tuple[float, ...] = ()  # absolute per-axis radii (rectangular)
    neighbor_mode: Literal["radius", "nearest"] = "radius"
    nearest_count: int = 0  # 0: number of basis terms + space dimension
    max_condition: float = 1e12  # Jacobi-scaled condition above which a point is singular
    backend: Literal["auto", "numpy", "numba"] = "auto"  # EFGM-fast/RKPM/MLS-RK/RPIM/CSRBF
    # --- kernel parameters
    gauss_k: int = 1  # exponent k of gauss1/gauss2 (1.21)-(1.22)
    gauss_c: float = 0.6  # gauss1 width c_I relative to the radius (Fig. 1.6)
    gauss_gamma: float = 0.6  # gauss2 radius / width ratio (thesis h_max in (1.22), Fig. 1.6)
    conic_k: int = 3  # conic exponent (Fig. 1.6)
    rbf_c: float = 0.5  # MQ / IMQ shape parameter c (Fig. 1.22)
    rbf_beta: float = 1.0  # MQ / IMQ / TPS exponent beta (Fig. 1.22)
    rbf_b: float = 2.0  # Gaussian RBF exp(-b r^2) (Fig. 1.22)
    wendland_dim: int = 0  # 0: use the space dimension for l = floor(d/2) + s + 1
    # --- singular / interpolating weights
    singular_weights: Literal["none", "laouar"] = "none"  # Laouar (1.43) on hull nodes
    laouar_power: float = 2.0  # W / r^power; thesis (1.43) reads power 1 (see mls.py)
    # --- method options
    hp_order: int = 2  # h-p clouds secondary basis order (> basis_order)
    sph_volume: Literal["auto", "trapezoid", "shepard"] = "auto"  # (1.86) 1D | (1.87)
    rki_primitive: Literal["breitkopf", "chen"] = "breitkopf"  # N_I of RKI (1.113)
    rbf_augment: int = 1  # polynomial order appended in RPIM (-1: none)
    pim_remedy: Literal["none", "rpim", "perturb", "rotate", "mta"] = "none"
    pim_epsilon: float = 0.1  # random node displacement factor (2.20)
    seed: int = 0  # random generator seed (PIM remedies)
    pim_basis: Literal["complete", "pascal"] = "complete"  # basis_order on m nearest | m = N_xi
    cpum_ratio: float = 0.4  # C-PUM Shepard radius / support radius (see cpum.py)
    cpum_alpha: Literal["thesis", "minnorm"] = "thesis"  # extra star coefficients (1.151) | lsq
    cpum_scale: Literal["star", "pair"] = "star"  # one scale per star | |x_J - x_I| (1.145)

    def check(self) -> None:
        """Raise :class:`InputError` naming a bad value and how to fix it."""

        def bad(key: str, fix: str) -> InputError:
            return InputError(f"meshfree setting {key}={getattr(self, key)!r} is invalid: {fix}")

        if self.method not in METHODS:
            raise bad("method", f"choose one of {', '.join(METHODS)}")
        if self.kernel not in KERNELS:
            raise bad("kernel", f"choose one of {', '.join(KERNELS)}")
        if not self.support > 0:
            raise bad("support", "give a positive radius factor, e.g. support=2.0")
        if self.support_shape not in ("radial", "rectangular"):
            raise bad("support_shape", "choose radial or rectangular")
        if self.basis_order not in (0, 1, 2):
            raise bad("basis_order", "choose 0 (constant), 1 (linear) or 2 (quadratic)")
        if self.derivatives not in ("full", "fast"):
            raise bad("derivatives", "choose full or fast")
        if self.batch_size < 1:
            raise bad("batch_size", "give a positive number of points per batch")
        if self.support_k < 1:
            raise bad("support_k", "give k >= 1 (the thesis uses 2 or 3)")
        if self.radius < 0 or any(r <= 0 for r in self.radius_axes):
            raise bad("radius", "radii must be positive (0 means: use support * c_I)")
        if self.neighbor_mode not in ("radius", "nearest"):
            raise bad("neighbor_mode", "choose radius or nearest")
        if self.nearest_count < 0:
            raise bad("nearest_count", "give a count >= 0 (0: automatic)")
        if not self.max_condition > 1:
            raise bad("max_condition", "give a bound > 1, e.g. 1e12")
        if self.gauss_k < 1 or not self.gauss_c > 0 or not self.gauss_gamma > 0:
            raise bad("gauss_k", "gauss_k >= 1, gauss_c > 0 and gauss_gamma > 0")
        if self.conic_k < 1:
            raise bad("conic_k", "give an exponent >= 1")
        if self.method == "hpclouds" and not self.basis_order < self.hp_order <= 4:
            raise bad(
                "hp_order", f"give basis_order < hp_order <= 4 (basis_order={self.basis_order})"
            )
        if self.singular_weights not in ("none", "laouar"):
            raise bad("singular_weights", "choose none or laouar")
        if not self.laouar_power > 0:
            raise bad("laouar_power", "give a positive exponent")
        for key, allowed in (
            ("backend", ("auto", "numpy", "numba")),
            ("rki_primitive", ("breitkopf", "chen")),
            ("sph_volume", ("auto", "trapezoid", "shepard")),
        ):
            if getattr(self, key) not in allowed:
                raise bad(key, f"choose one of {', '.join(allowed)}")


#: Unit, range and meaning of every :class:`MeshfreeSettings` key (``--set``, ``list SCENE``);
#: read by :func:`dolfinx_meshfree.params.check_values` before any computation.
MESHFREE_SPECS: dict[str, dict] = {
    "kernel": {"meaning": "weight / kernel function (docs/methods.md)", "choices": KERNELS},
    "support": {"range": "(0, 100]", "meaning": "radius factor: h_I = support x c_I (1.23)"},
    "support_shape": {"meaning": "radial or rectangular supports"},
    "basis_order": {"range": "[0, 2]", "meaning": "polynomial basis order (0, 1, 2)"},
    "interpolating": {"meaning": "Breitkopf modified weights (1.44): interpolating MLS/RK"},
    "derivatives": {"meaning": "EFGM derivatives: full (1.54)-(1.56) or fast LU (1.58)-(1.62)"},
    "batch_size": {"range": "[1, 1e7]", "meaning": "evaluation points per batch (memory)"},
    "auto_enlarge": {"meaning": "enlarge supports at singular points instead of stopping"},
    "support_k": {"range": "[1, 50]", "meaning": "c_I = distance to the k-th nearest node"},
    "radius": {"unit": "m", "range": "[0, 1e5]",
               "meaning": "> 0: one absolute support radius (overrides support)"},
    "radius_axes": {"unit": "m", "range": "(0, 1e5]",
                    "meaning": "absolute per-axis radii (rectangular supports)"},
    "neighbor_mode": {"meaning": "radius, or nearest (supports cover the nearest nodes)"},
    "nearest_count": {"range": "0 or [1, 1000]",
                      "meaning": "nodes per point, neighbor_mode=nearest (0: automatic)"},
    "max_condition": {"range": "(1, 1e300]", "meaning": "condition bound of a singular point"},
    "backend": {"meaning": "compiled (numba) or numpy core"},
    "gauss_k": {"range": "[1, 20]", "meaning": "exponent k of gauss1/gauss2 (1.21)-(1.22)"},
    "gauss_c": {"range": "(0, 100]", "meaning": "gauss1 width relative to the radius"},
    "gauss_gamma": {"range": "(0, 100]", "meaning": "gauss2 radius / width ratio (1.22)"},
    "conic_k": {"range": "[1, 20]", "meaning": "conic exponent"},
    "rbf_c": {"range": "(0, 1e3]", "meaning": "MQ / IMQ shape parameter c"},
    "rbf_beta": {"range": "[-10, 10]", "meaning": "MQ / IMQ / TPS exponent beta"},
    "rbf_b": {"range": "(0, 1e3]", "meaning": "Gaussian RBF exp(-b r^2)"},
    "wendland_dim": {"range": "[0, 3]", "meaning": "Wendland l = floor(d/2) + s + 1 (0: space d)"},
    "singular_weights": {"meaning": "Laouar singular weights (1.43) on hull nodes"},
    "laouar_power": {"range": "(0, 10]", "meaning": "Laouar W / r^power"},
    "hp_order": {"range": "[1, 4]", "meaning": "h-p clouds secondary order (> basis_order)"},
    "sph_volume": {"meaning": "SPH nodal volumes (1.86) 1D | (1.87)"},
    "rki_primitive": {"meaning": "RKI primitive N_I (1.113)"},
    "rbf_augment": {"range": "[-1, 2]", "meaning": "RPIM polynomial order appended (-1: none)"},
    "pim_remedy": {"meaning": "PIM singular-matrix remedy (thesis §2.2.4)"},
    "pim_epsilon": {"range": "(0, 0.5]", "meaning": "PIM perturb remedy: node shift factor (2.20)"},
    "seed": {"range": "[0, 4294967295]", "meaning": "random seed (PIM remedies)"},
    "pim_basis": {"meaning": "PIM basis: complete order on m nearest | m = N_xi"},
    "cpum_ratio": {"range": "(0, 1)", "meaning": "C-PUM Shepard radius / support radius"},
    "cpum_alpha": {"meaning": "C-PUM extra star coefficients (1.151) | least squares"},
    "cpum_scale": {"meaning": "C-PUM scale: one per star | |x_J - x_I| (1.145)"},
}

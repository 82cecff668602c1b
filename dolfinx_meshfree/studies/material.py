"""Material-point study: ``dolfinx-meshfree study material <path> --law LAW --params FILE``.

Runs one loading path of :data:`dolfinx_meshfree.materials.driver.PATHS` at a single point,
writes ``history.csv`` (columns :data:`COLUMNS`, one row per load step, tensor shear strain,
Pa, compression negative; p = tr(sigma)/3, q = sqrt(3 J2) >= 0, eps_v = tr(eps), radii of the
Hujeux mechanisms, NaN for laws without them) and PNG charts (q-eps, eps_v-eps, tau-gamma,
p-q) into ``--out DIR``. Parameter files are TOML: for ``hujeux`` the code_aster keywords of
:data:`dolfinx_meshfree.materials.hujeux.HUJEUX_KEYS`; for ``drucker-prager`` the fields of
:class:`DruckerPrager` (E, nu, phi, c, psi, matching); for ``hooke`` E and nu.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
from pathlib import Path

import numpy as np

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.io.output import write_csv
from dolfinx_meshfree.materials.driver import PATHS
from dolfinx_meshfree.materials.drucker_prager import DruckerPrager
from dolfinx_meshfree.materials.hooke import Hooke
from dolfinx_meshfree.materials.hujeux import hujeux_radii, load_hujeux_params
from dolfinx_meshfree.params import apply_overrides, parse_set_items

__all__ = ["COLUMNS", "history_table", "main"]

log = logging.getLogger(__name__)

COLUMNS = (
    "t", "eps_xx", "eps_yy", "eps_zz", "eps_xy", "sig_xx", "sig_yy", "sig_zz", "sig_xy",
    "p", "q", "eps_v", "eps_v_p", "r1", "r2", "r3", "r4", "r1c", "r2c", "r3c", "r4c",
)  # fmt: skip
LAWS = ("hujeux", "drucker-prager", "hooke")


def _load_law(name: str, path: Path | None, integration: str = "explicit"):
    """Build the law from its TOML file (validated before any computation).

    ``integration`` (``--set law_integration=explicit|implicit``) selects the Hujeux
    integration (sub-stepped explicit or backward Euler with the algorithmic tangent).
    """
    if name not in LAWS:
        raise InputError(f"unknown --law {name!r}; choose one of {', '.join(LAWS)}")
    if path is None:
        raise InputError(f"--law {name} needs --params FILE (TOML)")
    if name == "hujeux":
        return load_hujeux_params(path, integration=integration)
    from dolfinx_meshfree.io.readers import read_toml

    data = read_toml(path, "--params")  # missing, binary or bad TOML: one message
    cls = DruckerPrager if name == "drucker-prager" else Hooke
    valid = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(valid) - {"name", "source", "notes"})
    if unknown:
        raise InputError(f"{path}: unknown keys {unknown} for --law {name}; valid: {valid}")
    try:
        return cls(**{k: v for k, v in data.items() if k in valid})
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: {exc}") from exc


def history_table(history: dict) -> np.ndarray:
    """Rows of :data:`COLUMNS` (nsteps, 21) from a driver history."""
    eps, sig = history["eps"], history["sig"]
    p = sig[:, :3].mean(axis=1)
    dev = sig[:, :3] - p[:, None]
    j2 = 0.5 * (dev**2).sum(axis=1) + (sig[:, 3:] ** 2).sum(axis=1)
    n = len(eps)
    evp = np.full(n, np.nan)
    radii = np.full((n, 8), np.nan)
    for i, st in enumerate(history["states"]):
        if "hujeux" in st:
            R = hujeux_radii(st)
            evp[i] = R["eps_v_p"][0]
            radii[i] = np.concatenate([R["r"][0], R["rc"][0]])
        elif "eps_p" in st:
            evp[i] = np.trace(st["eps_p"][0])
        else:
            evp[i] = 0.0
    return np.column_stack(
        [history["t"], eps[:, [0, 1, 2, 3]], sig[:, [0, 1, 2, 3]], p, np.sqrt(3.0 * j2),
         eps[:, :3].sum(axis=1), evp, radii]
    )  # fmt: skip


def _charts(table: np.ndarray, path: str, out: Path) -> list[Path]:
    """q-eps, eps_v-eps, tau-gamma and p-q charts (PNG, Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = {name: table[:, i] for i, name in enumerate(COLUMNS)}
    if path == "biaxial-plane-strain":
        eps, elabel = -c["eps_yy"], "-eps_yy [-]"
    elif path in ("simple-shear-cyclic", "isotropic-cycle"):
        eps, elabel = 2.0 * c["eps_xy"], "gamma = 2 eps_xy [-]"
        if path == "isotropic-cycle":
            eps, elabel = -c["eps_v"], "-eps_v [-]"
    else:
        eps, elabel = -c["eps_zz"], "-eps_zz [-]"
    files = []

    def save(name, x, y, xl, yl, title):
        fig, ax = plt.subplots(figsize=(5.5, 4.0))
        ax.plot(x, y, lw=1.2)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(f"{path}: {title}")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(out / name)

    save("q_eps.png", eps, c["q"] / 1e3, elabel, "q = sqrt(3 J2) [kPa]", "q - eps")
    save("epsv_eps.png", eps, c["eps_v"], elabel, "eps_v [-] (compaction < 0)", "eps_v - eps")
    save("tau_gamma.png", 2.0 * c["eps_xy"], c["sig_xy"] / 1e3, "gamma = 2 eps_xy [-]",
         "tau = sig_xy [kPa]", "tau - gamma")  # fmt: skip
    save("p_q.png", -c["p"] / 1e3, (c["sig_xx"] - c["sig_zz"]) / 1e3, "p' = -tr(sigma)/3 [kPa]",
         "sig_xx - sig_zz [kPa]", "stress path")  # fmt: skip
    return files


def _epilog() -> str:
    lines = [
        "every path also takes --set law_integration=explicit|implicit (Hujeux; default "
        "explicit)",
        "paths and their --set keys (defaults):",
    ]
    for name, (cls, _) in PATHS.items():
        keys = ", ".join(f"{f.name}={f.default}" for f in dataclasses.fields(cls))
        doc = " ".join((cls.__doc__ or "").split())
        lines.append(f"  {name}: {keys}\n      {doc}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Run ``study material``; return 0. Bad input raises InputError (CLI exit status 2)."""
    ap = argparse.ArgumentParser(
        prog="dolfinx-meshfree study material",
        description=__doc__.splitlines()[0],
        epilog=_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("path", help=f"one of: {', '.join(PATHS)}")
    ap.add_argument("--law", default="hujeux", help=f"one of: {', '.join(LAWS)}")
    ap.add_argument("--params", type=Path, default=None, help="TOML parameter file")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="loading keys of the path (see below)")  # fmt: skip
    ap.add_argument("--out", type=Path, default=None, help="output directory")
    ap.add_argument("--quiet", action="store_true", help="print nothing on success")
    args = ap.parse_args(argv)
    if args.path not in PATHS:
        raise InputError(f"unknown material path {args.path!r}; choose one of {', '.join(PATHS)}")
    cls, run = PATHS[args.path]
    items = parse_set_items(args.set)
    integration = items.pop("law_integration", "explicit")
    if integration not in ("explicit", "implicit"):
        raise InputError(
            f"--set law_integration={integration}: use law_integration=explicit or implicit"
        )
    prm = apply_overrides(cls(), items)
    law = _load_law(args.law, args.params, integration)
    final = args.out or Path(f"out_material_{args.path}")
    from dolfinx_meshfree.io.targets import check_study_folder, study_outputs

    check_study_folder(final)  # before any computation
    history = run(law, prm)
    table = history_table(history)
    with study_outputs(final) as out:  # all-or-nothing (io/targets.py)
        write_csv(out / "history.csv", table, header=COLUMNS, fmt="%.10g")
        files = _charts(table, args.path, out)
    if not args.quiet:
        print(f"{args.path} ({args.law}): {len(table)} steps -> {final / 'history.csv'}, "
              f"{len(files)} charts")  # fmt: skip
    return 0

"""Implicit Hujeux kernel against frozen outputs: speed work must not change the results.

``data/hujeux_implicit_frozen.npz`` holds inputs and outputs of ``update_points_dec`` as
computed by the kernel before its performance work (commit 31f5f4e): the bench batch
(``bench/materials.py``: 5 pre-load increments, then one at 1e-5), a replay of its decisions
at a perturbed increment (a global Newton iterate), random histories with unloading at 5e-5
and 2e-4 ("now" reversals) and at 5e-5 with lagged reversals. The converged stress, state,
tangent D, start sensitivity DS must agree to round-off (the local Newton converges to
1e-11; the tolerances below leave 10x margin over the differences measured between the two
linear solvers) and the decisions (sub-step counts, reversals, returns to monotonic, active
sets, reversal memory) exactly. Regenerate (only for an intended change of results, from
the kernel of the commit that makes it, compiled from a temporary copy) with
``python tests/materials/test_hujeux_implicit_frozen.py --commit <sha>``.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from dolfinx_meshfree.materials import _hujeux_implicit as KI
from dolfinx_meshfree.materials.hujeux import (
    hujeux_data_path,
    load_hujeux_params,
    reference_implicit_kernel,
)

DATA = Path(__file__).with_name("data") / "hujeux_implicit_frozen.npz"
CASES = ("bench", "bench_replay", "hist5e-05", "hist0.0002", "lag5e-05")
NPTS = 24


def _inc(rng, size, nq):
    B = rng.normal(size=(nq, 3, 3))
    B = 0.5 * (B + np.swapaxes(B, 1, 2))
    B[:, 2, 2] -= 1.0
    return size * B


def _inputs(kernel):
    """Inputs (name -> P, sig, st, de, frz) built with ``kernel`` (histories evolve with it)."""
    law = load_hujeux_params(hujeux_data_path("hostun"))
    P = law.packed.copy()
    rng = np.random.default_rng(0)
    nq = 2000  # the bench batch; NPTS of its points are kept
    sig = np.tile(np.diag([-60e3, -60e3, -100e3]), (nq, 1, 1))
    state = law.initial_state(sig)
    for _ in range(5):
        sig, _, state = law.update(sig, state, _inc(rng, 1e-5, nq))
    de = _inc(rng, 1e-5, nq)
    out = {"bench": (P, sig[:NPTS], state["hujeux"][:NPTS], de[:NPTS], 0)}
    out["bench_replay"] = (P, sig[:NPTS], state["hujeux"][:NPTS], de[:NPTS] * (1 + 1e-3), 1)
    for name, size, seed, lag in (
        ("hist5e-05", 5e-5, 2, 0.0),
        ("hist0.0002", 2e-4, 3, 0.0),
        ("lag5e-05", 5e-5, 12, 1.0),
    ):
        Pc = P.copy()
        Pc[kernel.REVLAG] = lag
        r = np.random.default_rng(seed)
        s = np.tile(np.diag([-60e3, -60e3, -100e3]).astype(float), (10, 1, 1))
        t = law.initial_state(s)["hujeux"]
        S, T, D = [], [], []
        prev = _inc(r, size, 10)
        for i in range(30):  # every 4th increment reverses the last one
            d = -prev if i % 4 == 3 else _inc(r, size, 10)
            S.append(s), T.append(t), D.append(d)
            s, t, _, _ = kernel.update_points(Pc, s, t, d, 1)
            prev = d
        pick = slice(0, 300, 300 // NPTS)
        out[name] = (Pc, np.concatenate(S)[pick], np.concatenate(T)[pick],
                     np.concatenate(D)[pick], 0)  # fmt: skip
    return out


def _run(kernel, P, sig, st, de, frz, dec, mem):
    dec, mem = dec.copy(), mem.copy()
    s, t, D, DS, _its = kernel.update_points_dec(P, sig, st, de, 1, dec, frz, mem)
    return s, t, D, DS, dec, mem


def _generate(kernel=KI):
    data = {}
    for name, (P, sig, st, de, frz) in _inputs(kernel).items():
        if frz:  # the record of the deciding update of the same start state
            dec, mem = data["bench_dec"], data["bench_mem"]
        else:
            dec = np.zeros((len(sig), kernel.ND), np.int64)
            mem = np.zeros((len(sig), kernel.NMEM))
        out = _run(kernel, P, sig, st, de, frz, dec, mem)
        data.update({f"{name}_P": P, f"{name}_sig_n": sig, f"{name}_st_n": st,
                     f"{name}_de": de, f"{name}_frz": np.array(frz),
                     f"{name}_dec_in": dec, f"{name}_mem_in": mem})  # fmt: skip
        for key, v in zip(("sig", "st", "D", "DS", "dec", "mem"), out, strict=True):
            data[f"{name}_{key}"] = v
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **data)


def _padded(a, n, axis=-1):
    """``a`` with zeros appended along ``axis`` up to length ``n``.

    Parameters and decision-record slots added after the outputs were frozen are appended at
    the end of the packed layouts, and 0 is their "off" / "not taken" value (the lagged
    returns to monotonic MONOLAG, the step's sub-step count D_NSS): without the padding the
    kernel would read and write past the stored arrays.
    """
    width = [(0, 0)] * a.ndim
    width[axis] = (0, n - a.shape[axis])
    return np.pad(a, width)


def _check(kernel, name, d, tol_t=1e-10):
    g = lambda k: d[f"{name}_{k}"]  # noqa: E731
    nd = g("dec").shape[1]
    P = _padded(g("P"), kernel._E.NP)
    s, t, D, DS, dec, mem = _run(kernel, P, g("sig_n"), g("st_n"), g("de"), int(g("frz")),
                                 _padded(g("dec_in"), kernel.ND), g("mem_in"))  # fmt: skip
    assert np.array_equal(dec[:, :nd], g("dec")), f"{name}: decisions changed"
    assert np.array_equal(mem, g("mem")), f"{name}: reversal memory changed"
    assert np.abs(s - g("sig")).max() <= 1e-12 * np.abs(g("sig")).max()
    cols = [c for c in range(t.shape[1]) if c != KI.DRIFT]  # DRIFT: |f| left, round-off
    assert np.allclose(t[:, cols], g("st")[:, cols], rtol=1e-10, atol=1e-14), name
    for X, key in ((D, "D"), (DS, "DS")):
        ref = g(key)
        scale = np.abs(ref).reshape(len(ref), -1).max(axis=1)[:, None, None, None, None]
        assert np.max(np.abs(X - ref) / scale) <= tol_t, f"{name}: {key}"


@pytest.mark.parametrize("name", CASES)
def test_numba_kernel_matches_frozen_outputs(name):
    _check(KI, name, np.load(DATA))


def test_reference_twin_matches_frozen_outputs():
    _check(reference_implicit_kernel(), "bench", np.load(DATA))


def test_condensed_local_solve_matches_dense_solve():
    """factor_local / solve_local (condensed or full LU) solve the assembled local system.

    Jacobians of :func:`assemble` at the bench batch's start states with 1-4 active
    mechanisms (and a traction mechanism: the full LU); the backward error of the solution.
    """
    law = load_hujeux_params(hujeux_data_path("hostun"))
    P = law.packed
    d = np.load(DATA)
    sig, st, de = d["bench_sig_n"], d["bench_st_n"], d["bench_de"]
    rng = np.random.default_rng(5)
    NY, NM = KI.NY, KI.NM
    R, J, dY = np.zeros(NY), np.zeros((NY, NY)), np.zeros(NY)
    MV, DPS, SC = np.zeros((NM, 5, 6)), np.zeros((NM, 6, 6)), np.zeros((NM, 9))
    Q, V, piv = np.zeros((3, 5)), np.zeros((4, 6)), np.zeros(NY, dtype=np.int64)
    modes = set()
    for q in range(len(sig)):
        s6 = np.array([sig[q][KI.V_I[a], KI.V_J[a]] for a in range(6)])
        de6 = np.array([de[q][KI.V_I[a], KI.V_J[a]] for a in range(6)])
        for m, mt in ((1, 0), (2, 0), (3, 0), (4, 0), (2, 1)):
            idx = np.zeros(NY, dtype=np.int64)
            idx[:m] = rng.permutation(4)[:m]
            tidx = np.zeros(NY, dtype=np.int64)
            tidx[:mt] = 4 + rng.integers(3)
            Y = np.zeros(NY)
            Y[:6] = s6 + 2e3 * rng.normal(size=6)
            Y[6] = st[q, KI.EVP]
            for a in range(m):
                Y[7 + a] = st[q, KI.current_radius_slot(st[q], idx[a])] + 1e-3
                Y[7 + m + a] = 1e-6 * rng.random()
            args = (P, st[q], s6, st[q, KI.EVP], de6, Y, m, idx, mt, tidx, R, J, MV, DPS, SC, Q, V)
            if not KI.assemble(*args):
                continue
            n = 7 + 2 * m + mt
            A = J[:n, :n].copy()
            b = rng.normal(size=n)
            assert KI.factor_local(J, n, m, mt, piv)
            modes.add(int(piv[KI.PIV_MODE]))
            rhs = np.zeros(NY)
            rhs[:n] = b
            KI.solve_local(J, piv, n, m, rhs, dY)
            # backward error (the dense solve's is ~1e-16; J's condition number reaches 1e7)
            x = dY[:n]
            err = np.abs(A @ x - b).max() / (np.abs(A).max() * np.abs(x).max() + np.abs(b).max())
            assert err <= 1e-12, (q, m, mt, err)
    assert modes == {-1, 0}  # both the condensed solve and the full LU were exercised


def _kernel_at(commit: str):
    """The implicit kernel (and its explicit helpers) of a git commit, numba-compiled."""
    repo = Path(__file__).resolve().parents[2]
    tmp = Path(tempfile.mkdtemp(prefix="hujeux_frozen_"))

    def show(path):
        cmd = ["git", "-C", str(repo), "show", f"{commit}:dolfinx_meshfree/materials/{path}"]
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout

    (tmp / "frozen_hujeux_kernel.py").write_text(show("_hujeux_kernel.py"))
    implicit = show("_hujeux_implicit.py").replace(
        "from dolfinx_meshfree.materials import _hujeux_kernel as _E",
        "import frozen_hujeux_kernel as _E",
    )
    (tmp / "frozen_hujeux_implicit.py").write_text(implicit)
    sys.path.insert(0, str(tmp))
    import frozen_hujeux_implicit

    return frozen_hujeux_implicit


if __name__ == "__main__":
    args = sys.argv[1:]
    _generate(_kernel_at(args[1]) if args[:1] == ["--commit"] else KI)

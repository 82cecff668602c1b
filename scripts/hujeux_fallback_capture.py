"""Run the CLI in-process and capture the inputs of every explicit-fallback update of the implicit Hujeux law.

Usage: python scripts/hujeux_fallback_capture.py OUT.npz run infiernillo --set law_integration=implicit ...

Wraps ``Hujeux.update_with_start_sensitivity`` (no change to the computation): for each point
whose update ended in the explicit fallback (NSUB >= 1000) it stores the start stress, state,
strain increment, the step's decision record and memory as they were before the call, the
replay level and the packed parameters, so ``scripts/hujeux_fallback_reasons.py`` can replay
them through the pure-Python twin (docs/hujeux.md §7.1).
"""

import atexit
import sys

import numpy as np

from dolfinx_meshfree.materials import _hujeux_implicit as I
from dolfinx_meshfree.materials import _hujeux_kernel as K
from dolfinx_meshfree.materials import hujeux as H

OUT = sys.argv[1]
CAP = {
    "sig": [],
    "st": [],
    "de": [],
    "dec": [],
    "mem": [],
    "level": [],
    "call": [],
    "nsub": [],
    "P": [],
}
orig = H.Hujeux.update_with_start_sensitivity
ncall = [0]


def patched(self, sigma_n, state_n, d_eps):
    if self.integration != "implicit":
        return orig(self, sigma_n, state_n, d_eps)
    # snapshot the record (dec, mem) as it is before the call
    rec = self._records.get(id(state_n["hujeux"])) if self._records is not None else None
    dec0 = (
        rec[1].copy()
        if rec is not None and rec[0] is state_n["hujeux"] and len(rec[1]) == len(sigma_n)
        else None
    )
    mem0 = rec[3].copy() if dec0 is not None else None
    frozen = self._frozen
    cnt = rec[2] if dec0 is not None else 0
    out = orig(self, sigma_n, state_n, d_eps)
    ncall[0] += 1
    nsub = out[2]["hujeux"][:, K.NSUB]
    fb = np.nonzero(nsub >= 1000)[0]
    if len(fb):
        if dec0 is None:  # new record: zeros with the D_NSS init
            dec0 = np.zeros((len(sigma_n), I.ND), np.int64)
            dec0[:, I.D_NSS] = 0 if self.substeps == "step" else -1
            mem0 = np.zeros((len(sigma_n), I.NMEM))
        frz = frozen if frozen is not None else (cnt + 1 > H.DECIDING_UPDATES)
        level = (1 if self.freeze == "all" else 2) if frz else 0
        CAP["sig"].append(np.asarray(sigma_n)[fb])
        CAP["st"].append(np.asarray(state_n["hujeux"])[fb])
        CAP["de"].append(np.asarray(d_eps)[fb])
        CAP["dec"].append(dec0[fb])
        CAP["mem"].append(mem0[fb])
        CAP["level"].append(np.full(len(fb), level))
        CAP["call"].append(np.full(len(fb), ncall[0]))
        CAP["nsub"].append(nsub[fb])
        CAP["P"].append(np.tile(self._packed, (len(fb), 1)))
        if sum(len(a) for a in CAP["sig"]) % 50 < len(fb):
            save()
    return out


def save():
    if CAP["sig"]:
        np.savez(OUT, **{k: np.concatenate(v) for k, v in CAP.items()})


H.Hujeux.update_with_start_sensitivity = patched
atexit.register(save)
from dolfinx_meshfree.cli import main

rc = main(sys.argv[2:])
save()
print("captured", sum(len(a) for a in CAP["sig"]), "fallback point-updates in", ncall[0], "calls")
sys.exit(rc)

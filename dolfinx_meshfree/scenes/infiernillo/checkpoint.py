"""El Infiernillo checkpoint / restart: the committed state of a run, lossless (.npz).

A checkpoint holds the driver's state (U, V, A, P, Pd, sigma, grad u, the law's named state),
the construction stress sigma0, the histories so far and the construction diagnostics; a
restart must share every parameter but the run control (``checkpoint``, ``stop``,
``restart``, ``methods``, ``output_every``, ``output_interval``) and the method.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError
from dolfinx_meshfree.scenes.infiernillo.case import Parameters

__all__ = ["load_checkpoint", "save_checkpoint"]

Array = npt.NDArray[np.float64]


def _checkpoint_signature(p: Parameters, method: str) -> str:
    """The parameters a restart must share with its checkpoint (all but the run control)."""
    keep = {k: v for k, v in dataclasses.asdict(p).items()
            if k not in ("checkpoint", "stop", "restart", "methods", "output_every",
                         "output_interval")}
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

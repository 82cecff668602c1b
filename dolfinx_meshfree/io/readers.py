"""Input-file readers that fail with one message naming the file and what is wrong.

Every file a user hands in (mesh ``.msh``, node layout CSV, acceleration record, TOML
parameters, checkpoint ``.npz``) goes through here before any computation, so a parse or
content error never surfaces as the reader's own exception (gmsh, numpy, tomllib, zipfile).
"""

from __future__ import annotations

import json
import tomllib
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dolfinx_meshfree.errors import InputError

__all__ = [
    "CHECKPOINT_ARRAYS", "check_checkpoint", "check_file", "read_nodes",
    "read_text", "read_toml",
]

#: Arrays every checkpoint holds (``scenes/infiernillo/checkpoint.py`` save_checkpoint).
CHECKPOINT_ARRAYS = (
    "t", "U", "V", "A", "P", "Pd", "sigma", "grad_u", "sigma0", "times", "records",
    "signature", "info",
)


def _existing(path: str | Path, what: str) -> Path:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} {str(path)!r} not found; check the path")
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r} is a directory; give a file")
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r} is not a regular file")
    return path


def read_text(path: str | Path, what: str) -> str:
    """The UTF-8 text of ``path``; InputError if missing, empty, binary or unreadable."""
    path = _existing(path, what)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot be read ({exc.strerror})") from None
    if not data.strip():
        raise InputError(f"{what} {path}: the file is empty")
    if b"\x00" in data:
        raise InputError(f"{what} {path}: binary data, expected a text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{what} {path}: not UTF-8 text (byte {exc.start}); save it as plain text"
        ) from None


def read_toml(path: str | Path, what: str = "parameter file") -> dict[str, Any]:
    """A TOML file as a dict; InputError for a missing, binary or malformed file."""
    text = read_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} {path}: not valid TOML ({exc})") from None


def read_nodes(path: str | Path, min_nodes: int = 4) -> npt.NDArray[np.float64]:
    """Node layout (N, 2) from a CSV file with columns x, y (one header line allowed).

    Raises:
        InputError: missing/binary file, a non-numeric cell (line named), not two columns,
            non-finite values, fewer than ``min_nodes`` nodes, duplicated nodes, or nodes
            on one line (no area).
    """
    text = read_text(path, "node file")
    rows: list[list[float]] = []
    header_seen = False
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c.strip() for c in line.replace(";", ",").split(",")]
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not rows and not header_seen:
                header_seen = True  # one header line (x,y) before the data
                continue
            raise InputError(
                f"node file {path}, line {number}: {line[:60]!r} is not two numbers x,y"
            ) from None
        if len(values) != 2:
            raise InputError(
                f"node file {path}, line {number}: {len(values)} columns, expected x,y"
            )
        rows.append(values)
    nodes = np.array(rows, dtype=float).reshape(-1, 2)
    if not np.all(np.isfinite(nodes)):
        raise InputError(f"node file {path}: non-finite coordinates; give finite x,y")
    if len(nodes) < min_nodes:
        raise InputError(
            f"node file {path}: {len(nodes)} node(s); a patch needs at least {min_nodes} "
            "(the four corners of its rectangle and interior nodes)"
        )
    scale = max(float(np.ptp(nodes, axis=0).max()), 1e-300)
    _, counts = np.unique(np.round(nodes / scale, 12), axis=0, return_counts=True)
    if np.any(counts > 1):
        raise InputError(f"node file {path}: {int(np.sum(counts > 1))} duplicated node(s); "
                         "remove the repeated rows")
    centred = nodes - nodes.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-9 * scale * np.sqrt(len(nodes)):
        raise InputError(f"node file {path}: the nodes lie on one line (no area to mesh)")
    return nodes


def check_checkpoint(path: str | Path) -> dict[str, Any]:
    """Open a checkpoint ``.npz`` and check it is complete; returns its ``info`` dict.

    Raises:
        InputError: not a zip/npz file (damaged or truncated), arrays missing, non-finite
            state, or unreadable signature/info records.
    """
    path = _existing(path, "checkpoint")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in CHECKPOINT_ARRAYS if k not in z.files]
            if missing:
                raise InputError(
                    f"checkpoint {path}: incomplete, arrays {', '.join(missing)} missing; it "
                    "was not written by checkpoint=... or was cut short: rerun the checkpointed "
                    "run"
                )
            for k in ("t", "U", "V", "A", "sigma"):
                if not np.all(np.isfinite(z[k])):
                    raise InputError(f"checkpoint {path}: array {k} holds NaN/inf (damaged)")
            json.loads(str(z["signature"]))
            return json.loads(str(z["info"]))
    except InputError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError):
        # not numpy's message: it suggests allow_pickle, which a checkpoint never needs
        raise InputError(
            f"checkpoint {path}: damaged or not a checkpoint (not a complete numpy .npz "
            "archive); rerun the checkpointed run (--set checkpoint=T --out DIR) to write it again"
        ) from None


def check_record(path: str | Path) -> None:
    """Check an acceleration record file (two numeric columns t, a; seismic.load_record)."""
    from dolfinx_meshfree import seismic

    read_text(path, "record file")
    seismic.load_record(path, "m/s2", dt=None)


def check_file(kind: str, path: str | Path) -> None:
    """Check the file ``path`` of ``kind``; InputError naming the file and what is wrong.

    Kinds: ``msh``, ``nodes``, ``record``, ``checkpoint``, ``toml``.
    """
    from dolfinx_meshfree.meshing import check_msh  # the .msh reading stage owns its checks

    checks = {
        "msh": check_msh, "nodes": read_nodes, "record": check_record,
        "checkpoint": check_checkpoint, "toml": read_toml,
    }
    if kind not in checks:
        raise ValueError(f"unknown file kind {kind!r}")
    checks[kind](path)

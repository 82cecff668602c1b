"""Scene parameters: frozen dataclasses whose field names are the ``--set`` keys.

Every key declares its unit, admissible range and meaning ONCE, as a :class:`Spec`: in the
field's metadata (``x: float = spec(1.0, "m", "(0, inf)", "what x is")``), or, for a key whose
name means the same everywhere (``E``, ``nu``, ``dt``, ...), in :data:`COMMON`, or in a
``SPECS`` dict keyed by field name that a scene module keeps beside its dataclass (see
:func:`collect_specs`). :func:`check_values` checks every key against its spec before any
computation (``KEY=VALUE: need RANGE [unit]``, exit 2) and ``dolfinx-meshfree list SCENE``
prints the same table.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from dolfinx_meshfree.errors import InputError

__all__ = [
    "COMMON", "MAX_STEPS", "Spec", "apply_overrides", "check_values", "collect_specs",
    "describe", "parse_set_items", "parse_value", "spec", "to_jsonable",
]

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}

#: Cap on the number of time steps of one run (t_end / dt): keeps histories in memory and
#: the run time bounded; a longer run is split with checkpoint/restart where the scene has them.
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class Spec:
    """Unit, admissible range and meaning of one parameter.

    Attributes:
        unit: SI unit as the user types the value (``"Pa"``, ``"kPa"``, ``"m"``, ``"-"``).
        range: Admissible values: intervals such as ``"(0, inf)"``, ``"[0, 90)"``,
            ``"[1, 30]"``, joined by ``" or "``; a bare number is one allowed value
            (``"0 or [1, 30]"``: 0 means "automatic"). Empty: any finite value. For tuples
            the range applies to every entry.
        meaning: One line for ``list SCENE``.
        length: Required number of entries of a tuple value (0: any).
        choices: Allowed strings of a ``str`` key that is not a ``Literal``; an empty string
            is always allowed where the default is empty.
        file: A non-empty value names a file of this kind, read and checked before the run
            (``"msh"``, ``"nodes"``, ``"record"``, ``"checkpoint"``, ``"toml"``); ``special``
            values are names, not files.
        special: String values that are names (``"synthetic"``), not file paths.
        needs_out: A non-zero value writes files into ``--out``, which must then be given.
    """

    unit: str = "-"
    range: str = ""
    meaning: str = ""
    length: int = 0
    choices: tuple[str, ...] = ()
    file: str = ""
    special: tuple[str, ...] = ()
    needs_out: bool = False

    def admits(self, value: float) -> bool:
        """True if the number ``value`` lies in :attr:`range` (and is finite)."""
        if not math.isfinite(value):
            return False
        return not self.range or any(_in(value, part) for part in _parse_range(self.range))

    def need(self) -> str:
        """``"RANGE [unit]"`` for messages."""
        rng = self.range or "a finite number"
        return f"{rng} [{self.unit}]" if self.unit and self.unit != "-" else rng


def spec(default: Any, unit: str = "-", range: str = "", meaning: str = "", **kw: Any) -> Any:  # noqa: A002
    """A dataclass field with ``default`` and its :class:`Spec` in the metadata."""
    s = Spec(unit, range, meaning, **kw)
    if isinstance(default, list | dict | set):
        raise TypeError("mutable default")
    return dataclasses.field(default=default, metadata={"spec": s})  # MISSING: a required field


_NUM = r"[-+]?(?:inf|\d+(?:\.\d*)?(?:e[-+]?\d+)?|\.\d+(?:e[-+]?\d+)?)"
_INTERVAL = re.compile(rf"^([\[(])\s*({_NUM})\s*,\s*({_NUM})\s*([\])])$", re.IGNORECASE)


def _parse_range(text: str) -> list[tuple[float, float, bool, bool]]:
    """``"0 or (1, 3]"`` -> [(0, 0, True, True), (1, 3, False, True)]."""
    parts = []
    for raw in text.split(" or "):
        raw = raw.strip()
        m = _INTERVAL.match(raw)
        if m:
            parts.append((float(m[2]), float(m[3]), m[1] == "[", m[4] == "]"))
        else:
            v = float(raw)
            parts.append((v, v, True, True))
    return parts


def _in(value: float, part: tuple[float, float, bool, bool]) -> bool:
    lo, hi, lo_closed, hi_closed = part
    above = value >= lo if lo_closed else value > lo
    below = value <= hi if hi_closed else value < hi
    return above and below


#: Keys that mean the same in every scene that has them (a field's own metadata wins).
COMMON: dict[str, Spec] = {
    "E": Spec("Pa", "(0, 1e13]", "Young's modulus"),
    "nu": Spec("-", "(-1, 0.5)", "Poisson's ratio"),
    "rho": Spec("kg/m^3", "(0, 1e5]", "mass density"),
    "mesh_size": Spec("m", "(0, inf)", "element size"),
    "cell": Spec("-", "", "cell type of the integration mesh"),
    "quad_degree": Spec("-", "0 or [1, 30]", "Gauss degree (0: 2 x the basis degree)"),
    "dirichlet": Spec("-", "", "essential-BC technique (strong, Nitsche, penalty, ...)"),
    "nitsche_alpha": Spec("-", "(0, 1e12]", "Nitsche/penalty factor: beta = alpha E / h"),
    "integration": Spec("-", "", "integration technique (docs/methods.md)"),
    "grid_cells": Spec("-", "[1, 1000]", "background grid cells per direction"),
    "ramp": Spec("-", "", "FE-meshfree coupling ramp, (1.48) or (1.52)"),
    "fe_exclude": Spec("-", "", "FE couplings: exclude FE nodes from meshfree neighbourhoods"),
    "field": Spec("-", "", "vector elasticity or scalar Poisson"),
    "dt": Spec("s", "(0, 1e6]", "time step"),
    "t_end": Spec("s", "(0, 1e7]", "end time"),
    "beta": Spec("-", "(0, 0.5]", "Newmark beta (0.25: trapezoidal)"),
    "gamma": Spec("-", "[0.5, 1]", "Newmark gamma (0.5: no numerical damping)"),
    "strain": Spec("-", "", "small strain or finite strain (total Lagrangian)"),
    "rate": Spec("-", "", "objective stress rate when strain=finite",
                 choices=("small", "jaumann", "hughes-winget", "green-naghdi", "ul-plain",
                          "tl-incremental")),
    "newton": Spec("-", "", "full or modified Newton"),
    "solver": Spec("-", "", "linear models: one factorisation per step size (auto, linear) "
                            "or Newton iterations (solvers.linear_step)"),
    "mass": Spec("-", "", "mass matrix: consistent, lumped (row sum; HRZ for quadratic FE) or "
                          "lumped-hrz (HRZ for any space; solvers.mass)"),
    "integrator": Spec("-", "", "time scheme: thesis Newmark/GN11, generalised-alpha or HHT "
                       "(docs/time-integration.md)"),
    "rho_inf": Spec("-", "[0, 1]", "spectral radius at infinite frequency (generalized-alpha "
                    "0..1, hht 0.5..1; 1: no numerical dissipation)"),
    "tol": Spec("-", "(0, 1)", "Newton tolerance, residual (against the step's physical force "
                "scale) and increment"),
    "assembler": Spec("-", "", "cell integrals: our assembler or dolfinx UFL (FE only)"),
    "rayleigh_alpha": Spec("1/s", "[0, 1e6]", "Rayleigh damping C = alpha M + beta K0"),
    "rayleigh_beta": Spec("s", "[0, 1e3]", "Rayleigh damping C = alpha M + beta K0"),
    "load": Spec("kPa", "[-1e7, 1e7]", "surface load"),
    "height": Spec("m", "(0, 1e5]", "height"),
    "width": Spec("m", "(0, 1e5]", "width"),
    "length": Spec("m", "(0, 1e5]", "length"),
    "nodes_file": Spec("-", "", "CSV x,y node layout (empty: the shipped layout)", file="nodes"),
    "output_interval": Spec("s", "[0, 1e7]", "ParaView time series (XDMF) of u, v, p, effective "
                            "stress and plastic state every this many seconds (0: final state "
                            "only)", needs_out=True),
}


def collect_specs(cls: type, extra: Mapping[str, Any] | None = None) -> dict[str, Spec]:
    """The :class:`Spec` of every field of dataclass ``cls`` that has one.

    Precedence: ``extra`` (a scene's ``SPECS`` dict, values :class:`Spec` or keyword dicts)
    over the field's metadata over :data:`COMMON`.
    """
    out: dict[str, Spec] = {}
    for f in dataclasses.fields(cls):
        s = None
        if extra and f.name in extra:
            s = extra[f.name]
            s = s if isinstance(s, Spec) else Spec(**s)
        elif "spec" in f.metadata:
            s = f.metadata["spec"]
        elif f.name in COMMON:
            s = COMMON[f.name]
        if s is not None:
            out[f.name] = s
    return out


def _resolve(annotation: Any) -> Any:
    if isinstance(annotation, str):  # postponed annotations
        annotation = eval(annotation, {"typing": typing, "tuple": tuple})  # noqa: S307
    return annotation


def _choices(annotation: Any) -> tuple[str, ...]:
    annotation = _resolve(annotation)
    if typing.get_origin(annotation) is typing.Literal:
        return tuple(map(str, typing.get_args(annotation)))
    return ()


def check_values(params: Any, specs: Mapping[str, Spec], what: str = "") -> None:
    """Check every value of the dataclass ``params`` against ``specs``; one InputError for all.

    Numbers must be finite and inside the range, tuples of the declared length, strings one of
    the choices, files readable and of their kind (:mod:`dolfinx_meshfree.io.readers`).
    Cross-field rules stay in the dataclass's own ``check()``.
    """
    problems: list[str] = []
    hints = typing.get_type_hints(type(params))
    for name, s in specs.items():
        value = getattr(params, name)
        problem = _check_one(name, value, s, hints.get(name))
        if problem:
            problems.append(problem)
    if problems:
        where = f" ({what})" if what else ""
        raise InputError("; ".join(problems) + where)
    dt = getattr(params, "dt", None)
    end_key = next((k for k in ("t_end", "duration") if hasattr(params, k)), None)
    if isinstance(dt, float) and dt > 0 and end_key is not None:
        step_count(float(getattr(params, end_key)), dt, f"{end_key}/dt")


def _fmt(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(map(_fmt, value))
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _check_one(name: str, value: Any, s: Spec, annotation: Any) -> str | None:
    shown = f"{name}={_fmt(value)}"
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int | float):
        if not s.admits(float(value)):
            return f"{shown}: need {s.need()}" + (f" ({s.meaning})" if s.meaning else "")
        return None
    if isinstance(value, tuple):
        if s.length and len(value) != s.length:
            return f"{shown}: need {s.length} comma-separated values, each {s.need()}"
        bad = [v for v in value if isinstance(v, int | float) and not s.admits(float(v))]
        if bad:
            return f"{shown}: need every entry in {s.need()}"
        return None
    if isinstance(value, str):
        if s.choices and value and value not in s.choices:
            return f"{shown}: choose one of {', '.join(s.choices)}"
        if s.file and value and value not in s.special:
            from dolfinx_meshfree.io.readers import check_file

            try:
                check_file(s.file, value)
            except InputError as exc:
                return f"{name}: {exc}"
    return None


def step_count(t_end: float, dt: float, keys: str = "t_end/dt") -> int:
    """Number of steps ``ceil(t_end / dt)``; InputError above :data:`MAX_STEPS`."""
    n = math.ceil(t_end / dt - 1e-9)
    if n > MAX_STEPS:
        raise InputError(
            f"{keys} = {t_end:g}/{dt:g} = {n:.3g} steps: the cap is {MAX_STEPS:,} steps per run; "
            f"use dt >= {t_end / MAX_STEPS:.3g} s or a shorter end time"
        )
    return n


def describe(cls: type, specs: Mapping[str, Spec], defaults: Any = None) -> list[str]:
    """Lines ``key  default  [unit]  range  meaning`` for ``list SCENE``."""
    defaults = defaults if defaults is not None else cls()
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        if f.name == "method":
            continue
        s = specs.get(f.name, Spec())
        choices = _choices(hints.get(f.name)) or s.choices
        rng = " | ".join(choices) if choices else (s.range or _kind(hints.get(f.name)))
        value = getattr(defaults, f.name)
        shown = repr(value) if value == "" else _fmt(value)
        rows.append((f.name, shown, s.unit, rng, s.meaning))
    w = [max(len(r[i]) for r in rows) for i in range(3)] if rows else [0] * 3
    return [
        f"  {k:{w[0]}s}  {d:{w[1]}s}  [{u}]{' ' * (w[2] - len(u))}  {r}  -- {m}".rstrip(" -")
        for k, d, u, r, m in rows
    ]


def _kind(annotation: Any) -> str:
    annotation = _resolve(annotation)
    if annotation is bool:
        return "true | false"
    if annotation is str:
        return "text"
    return getattr(annotation, "__name__", str(annotation))


def parse_set_items(items: Iterable[str]) -> dict[str, str]:
    """Split ``KEY=VALUE`` strings (from ``--set``) into a dict; raise InputError if malformed."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(
                f"malformed --set {item!r}: expected KEY=VALUE, e.g. --set mesh_size=0.5"
            )
        out[key] = value.strip()
    return out


def parse_value(text: str, annotation: Any, key: str) -> Any:
    """Convert the string ``text`` to the type ``annotation`` of parameter ``key``."""
    annotation = _resolve(annotation)
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    try:
        if origin in (typing.Union, types.UnionType):
            if text.lower() in {"none", "null", ""} and type(None) in args:
                return None
            (inner,) = [a for a in args if a is not type(None)]
            return parse_value(text, inner, key)
        if origin is typing.Literal:
            if text not in args:
                raise InputError(f"--set {key}={text!r}: choose one of {', '.join(map(str, args))}")
            return text
        if origin is tuple:
            parts = [p for p in text.replace(";", ",").split(",") if p.strip()]
            inner = args[0] if args else str
            return tuple(parse_value(p.strip(), inner, key) for p in parts)
        if annotation is bool:
            low = text.lower()
            if low in _TRUE:
                return True
            if low in _FALSE:
                return False
            raise ValueError(text)
        if annotation is int:
            value = int(text)
            if abs(value) > 2**53:  # beyond any count a run can hold; keeps floats exact
                raise InputError(f"--set {key}={text}: integer too large (|value| <= 2^53)")
            return value
        if annotation is float:
            value = float(text)
            if not math.isfinite(value):
                raise InputError(f"--set {key}={text!r}: need a finite number")
            return value
        if annotation is str:
            if "\x00" in text:
                raise ValueError(text)
            return text
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(
            f"--set {key}={text!r}: not a valid {getattr(annotation, '__name__', annotation)}"
        ) from exc
    raise InputError(f"--set {key}: parameters of type {annotation} cannot be set from the CLI")


def apply_overrides[T](
    params: T, overrides: dict[str, str], specs: Mapping[str, Spec] | None = None
) -> T:
    """Return a copy of the dataclass ``params`` with ``overrides`` (strings) parsed and applied.

    Every value (overridden or default) is then checked against ``specs`` (default: the
    field metadata and :data:`COMMON`), and the dataclass's own ``check()`` runs the
    cross-field rules.

    Raises:
        InputError: an unknown key (the message lists the valid ones), a malformed value or
            one outside its range.
    """
    fields = {f.name: f for f in dataclasses.fields(params)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(type(params))
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise InputError(
            f"unknown parameter(s) {', '.join(unknown)} for {type(params).__module__}; "
            f"valid keys: {', '.join(sorted(fields))}"
        )
    values = {k: parse_value(v, hints[k], k) for k, v in overrides.items()}
    new = dataclasses.replace(params, **values)  # type: ignore[type-var]
    check_values(new, specs if specs is not None else collect_specs(type(params)))
    check = getattr(new, "check", None)
    if callable(check):
        check()
    return new


def to_jsonable(params: Any) -> dict[str, Any]:
    """Dataclass -> plain dict for the JSON ``parameters`` entry (tuples become lists)."""
    return {
        k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(params).items()
    }

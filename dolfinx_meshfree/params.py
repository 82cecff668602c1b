"""Scene parameters: frozen dataclasses whose field names are the ``--set`` keys."""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterable
from typing import Any

from dolfinx_meshfree.errors import InputError

__all__ = ["apply_overrides", "parse_set_items", "parse_value", "to_jsonable"]

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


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
    if isinstance(annotation, str):  # postponed annotations
        annotation = eval(annotation, {"typing": typing, "tuple": tuple})  # noqa: S307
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
            return int(text)
        if annotation is float:
            value = float(text)
            if value != value or value in (float("inf"), float("-inf")):
                raise ValueError(text)
            return value
        if annotation is str:
            return text
    except ValueError as exc:
        raise InputError(
            f"--set {key}={text!r}: not a valid {getattr(annotation, '__name__', annotation)}"
        ) from exc
    raise InputError(f"--set {key}: parameters of type {annotation} cannot be set from the CLI")


def apply_overrides[T](params: T, overrides: dict[str, str]) -> T:
    """Return a copy of the dataclass ``params`` with ``overrides`` (strings) parsed and applied.

    Raises:
        InputError: an unknown key (the message lists the valid ones) or a malformed value.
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
    check = getattr(new, "check", None)
    if callable(check):
        check()
    return new


def to_jsonable(params: Any) -> dict[str, Any]:
    """Dataclass -> plain dict for the JSON ``parameters`` entry (tuples become lists)."""
    return {
        k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(params).items()
    }

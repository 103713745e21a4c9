"""Import ``"module:Class"`` references and check keyword arguments against a constructor.

Why one helper: blocks, Python components, start-state providers and post-processors are all
named this way in a system file, and a user who mistypes any of them should get the same kind
of message (what is missing, what exists).  Keyword arguments are checked against the
constructor's signature and type hints before it is called, so ``kp = "abc"`` is reported as
"parameter 'kp' must be a number" instead of a TypeError from deep inside the constructor.
"""

from __future__ import annotations

import importlib
import inspect
import types
import typing
from collections.abc import Mapping
from typing import Any


def listing(names: Any) -> str:
    names = list(names)
    return ", ".join(sorted(names)) if names else "(none)"


def import_target(target: Any, what: str) -> tuple[type | None, str | None]:
    """``(class, None)`` or ``(None, problem)`` for a ``"module:Class"`` reference."""
    if not isinstance(target, str) or ":" not in target:
        return None, f"{what} must be \"module:Class\", got {target!r}"
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:
        return None, f"cannot import module '{module_name}': {type(exc).__name__}: {exc}"
    obj = getattr(module, attr, None)
    if obj is None:
        public = [n for n in dir(module) if not n.startswith("_") and isinstance(getattr(module, n), type)]
        return None, f"module '{module_name}' has no '{attr}'; its classes: {listing(public)}"
    return obj, None


_KINDS: dict[type, str] = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def _accepted(annotation: Any) -> tuple[type, ...] | None:
    """The plain types an annotation admits, or None when it is not something we can check."""
    if annotation in _KINDS:
        return (annotation,)
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        out: list[type] = []
        for arg in typing.get_args(annotation):
            if arg is type(None):
                out.append(type(None))
            elif arg in _KINDS:
                out.append(arg)
            else:
                return None
        return tuple(out)
    return None


def _matches(value: Any, accepted: tuple[type, ...]) -> bool:
    for kind in accepted:
        if kind is type(None) and value is None:
            return True
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return True
        if kind is int and isinstance(value, int) and not isinstance(value, bool):
            return True
        if kind is bool and isinstance(value, bool):
            return True
        if kind is str and isinstance(value, str):
            return True
    return False


#: (callable, its __init__) -> (signature, type hints); see _interface
_INTERFACES: dict[tuple[Any, Any], tuple[inspect.Signature | None, dict[str, Any]]] = {}


def _interface(cls: Any) -> tuple[inspect.Signature | None, dict[str, Any]]:
    """The signature and type hints of ``cls(...)``, worked out once per callable.

    Why cached: a batch re-checks every case's system, and the two cost ~0.35 ms per case for
    Fig. 6's block and start provider (typing re-compiles each string annotation each time),
    a quarter of loading a case (measured).  The key holds the class's ``__init__`` too, so a
    class given another constructor is looked at again."""
    key = (cls, getattr(cls, "__init__", None) if isinstance(cls, type) else None)
    try:
        return _INTERFACES[key]
    except KeyError:
        pass
    except TypeError:  # an unhashable callable: not cached
        key = None
    try:
        sig: inspect.Signature | None = inspect.signature(cls)
    except (TypeError, ValueError):
        sig = None
    try:
        hints = typing.get_type_hints(cls.__init__) if isinstance(cls, type) else typing.get_type_hints(cls)
    except Exception:
        hints = {}
    if key is not None:
        _INTERFACES[key] = (sig, hints)
    return sig, hints


def kwargs_problems(cls: Any, kwargs: Mapping[str, Any], skip: tuple[str, ...] = ()) -> list[str]:
    """Unknown or mistyped keyword arguments of ``cls(...)``, each named with what is allowed."""
    sig, hints = _interface(cls)
    if sig is None:
        return []
    params = {n: p for n, p in sig.parameters.items() if n not in skip}
    open_kwargs = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    named = [n for n, p in params.items() if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)]
    problems: list[str] = []
    for key, value in kwargs.items():
        if key not in named:
            if not open_kwargs:
                problems.append(f"unknown parameter '{key}'; parameters: {listing(named)}")
            continue
        accepted = _accepted(hints.get(key, inspect.Parameter.empty))
        if accepted is not None and not _matches(value, accepted):
            want = " or ".join("none" if k is type(None) else _KINDS[k] for k in accepted)
            problems.append(f"parameter '{key}' must be {want}, got {value!r}")
    return problems

"""Dataclass configs: validation errors, and building configs from dicts and CLI flags."""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import json
import math
import re
import types
import typing
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from common.errors import ConfigError

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Bounds:
    """Inclusive integer bounds, as `Annotated[int, Bounds(low, high)]` metadata."""

    low: int
    high: int


SEED_MAX = 2**32 - 1  # the seeds numpy, torch and transformers' set_seed all accept
Seed = typing.Annotated[int, Bounds(0, SEED_MAX)]


def check_range(name: str, value: int, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be an integer in {low}..{high}, got {value!r}")


def seed_option(text: str) -> int:
    """The argparse type of a `--seed` flag: an integer in 0..SEED_MAX, as a config's `Seed`."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{SEED_MAX}, got {text!r}")
    return value


def _field_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def flag(name: str) -> str:
    """The command-line option of a dataclass field: `sweep_limit` -> `--sweep-limit`."""
    return "--" + name.replace("_", "-")


def _required(f: dataclasses.Field) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _built(cls: type[T], kwargs: dict) -> T:
    """`cls(**kwargs)`, then its `validate()` where it has one."""
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate()
    return obj


# a union member's container type -> the values it holds (an error inside one is the one to say)
_CONTAINERS: dict[Any, type | tuple[type, ...]] = {
    dict: dict,
    list: (list, tuple),
    tuple: (list, tuple),
}


def coerce(value: Any, hint: Any, where: str) -> Any:
    """Check `value` against a simple type hint, converting int to float where allowed."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin is typing.Annotated:
        value = coerce(value, args[0], where)
        for bounds in hint.__metadata__:
            if isinstance(bounds, Bounds):
                check_range(where, value, bounds.low, bounds.high)
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors, inner = [], []  # inner: errors inside a mapping or list the value is
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
                kind = _CONTAINERS.get(typing.get_origin(arg))
                if kind is not None and isinstance(value, kind):
                    inner.append(str(exc))
        raise ConfigError((inner or errors or [f"{where}: bad value {value!r}"])[0])
    if origin is typing.Literal:
        if value not in args:
            choices = ", ".join(repr(a) for a in args)
            raise ConfigError(f"{where} must be one of {choices}, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} must be a list, got {value!r}")
        item = args[0] if args else Any
        return [coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where} must be a mapping, got {value!r}")
        val_hint = args[1] if len(args) == 2 else Any
        return {str(k): coerce(v, val_hint, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(hint):
        if isinstance(value, hint):
            return value  # built (and checked) already
        try:
            return from_dict(hint, value, where)
        except ConfigError as exc:
            text = str(exc)
            if text.startswith(where):
                raise
            # the dataclass's own check names its options as flags: name them as keys here
            text = re.sub(r"--([a-z][a-z-]*)", lambda m: m[1].replace("-", "_"), text)
            raise ConfigError(f"{where}: {text}") from None
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ConfigError(f"{where} must be a finite number, got {value!r}")
            return float(value)
        raise ConfigError(f"{where} must be a number, got {value!r}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{where} must be an integer, got {value!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where} must be true or false, got {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{where} must be a string, got {value!r}")
    return value


def check_types(obj: Any, name: Callable[[str], str] = str) -> None:
    """Check every field of a dataclass instance against its type hint, as `from_dict`
    checks a config's values, so a public constructor called from Python gets the same
    one-line errors as a flag or a YAML key (each field named by `name(field)`)."""
    hints = _field_types(type(obj))
    for f in dataclasses.fields(obj):
        if f.init:
            object.__setattr__(
                obj, f.name, coerce(getattr(obj, f.name), hints[f.name], name(f.name))
            )


def closest(name: str, candidates: Iterable[str]) -> str:
    """' (did you mean X?)' for the closest candidate, or ''."""
    match = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {match[0]!r}?)" if match else ""


def unknown_key(where: str, key: str, known: Iterable[str]) -> ConfigError:
    known = list(known)
    hint = closest(key, known) or f" (known: {', '.join(known)})"
    return ConfigError(f"{where}: unknown key {key!r}{hint}")


def from_dict(cls: type[T], data: Any, where: str = "config") -> T:
    """Build dataclass `cls` from a mapping, rejecting unknown keys and mistyped values.

    A field with metadata `rest=check` takes every key the class does not declare, each
    checked and coerced by `check(key, value, where, declared names)` (pass-through
    options)."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    hints = _field_types(cls)
    # a field with metadata `config=False` is set by the program, never by a config file
    fields = [f for f in dataclasses.fields(cls) if f.init and f.metadata.get("config", True)]
    rest = next((f for f in fields if f.metadata.get("rest")), None)
    names = [f.name for f in fields if f is not rest]
    unknown = sorted(set(map(str, data)) - set(names))
    if unknown and rest is None:
        raise unknown_key(where, unknown[0], names)
    kwargs = {k: coerce(v, hints[k], f"{where}.{k}") for k, v in data.items() if k in names}
    if rest is not None:
        check = rest.metadata["rest"]
        kwargs[rest.name] = {k: check(k, data[k], f"{where}.{k}", names) for k in unknown}
    missing = [f.name for f in fields if _required(f) and f.name not in kwargs]
    if missing:
        raise ConfigError(f"{where}: {missing[0]} is required")
    return _built(cls, kwargs)


def add_arguments(parser: argparse.ArgumentParser, cls: type) -> None:
    """Expose the fields of dataclass `cls` as `--field-name` options: scalars take one value,
    lists one or more (`nargs="+"`), mappings `KEY=VALUE` once per key; a field with metadata
    `cli=False` is left out. Unset options stay None, so the dataclass supplies its defaults."""
    hints = _field_types(cls)
    for f in dataclasses.fields(cls):
        if not f.metadata.get("cli", True):
            continue
        hint = _optional_inner(hints[f.name])
        option = flag(f.name)
        help_text = f.metadata.get("help", "")
        origin = typing.get_origin(hint)
        if origin is dict:
            parser.add_argument(
                option, dest=f.name, action="append", metavar="KEY=VALUE", help=help_text
            )
            continue
        many = origin in (list, tuple)
        element = typing.get_args(hint)[0] if many else hint
        kind = _scalar_kind(element)
        if kind is bool:
            parser.add_argument(
                option,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=None,
                help=help_text,
            )
            continue
        choices = typing.get_args(element) if typing.get_origin(element) is typing.Literal else None
        required = _required(f)
        if not required:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            shown = " ".join(map(str, default)) if many else default
            help_text = f"{help_text} (default: {shown})"
        parser.add_argument(
            option,
            dest=f.name,
            type=kind,
            nargs="+" if many else None,
            choices=choices,
            default=None,
            required=required,
            help=help_text,
        )


def _optional_inner(hint: Any) -> Any:
    """`X | None` -> X, `Annotated[X, ...]` -> X (other hints unchanged)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            hint = args[0]
    if typing.get_origin(hint) is typing.Annotated:
        return typing.get_args(hint)[0]
    return hint


def _scalar_kind(hint: Any) -> Any:
    hint = _optional_inner(hint)
    if typing.get_origin(hint) is typing.Literal:
        return type(typing.get_args(hint)[0])
    return hint


def _pairs(items: list[str], hint: Any, option: str) -> dict[str, Any]:
    """`KEY=VALUE` items as a mapping, each value converted to the mapping's value type."""
    kind = _scalar_kind(typing.get_args(hint)[1]) if typing.get_args(hint) else str
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"{option} takes KEY=VALUE, got {item!r}")
        try:
            out[key] = kind(value)
        except ValueError:
            what = {int: "an integer", float: "a number"}.get(kind, kind.__name__)
            raise ConfigError(f"{option} {item}: {value!r} is not {what}") from None
    return out


def from_namespace(cls: type[T], namespace: argparse.Namespace) -> T:
    """Build `cls` from the options `add_arguments` added (unset ones keep their defaults)."""
    hints = _field_types(cls)
    values = {}
    for f in dataclasses.fields(cls):
        value = getattr(namespace, f.name, None)
        if value is None:
            continue
        hint = _optional_inner(hints[f.name])
        if typing.get_origin(hint) is dict and isinstance(value, list):
            value = _pairs(value, hint, flag(f.name))
        values[f.name] = coerce(value, hints[f.name], flag(f.name))
    return _built(cls, values)


def config_changes(
    stored: dict, current: dict, may_change: Iterable[str] = (), defaults: dict | None = None
) -> list[str]:
    """Top-level keys whose values differ between a stored run config and the current one
    (after a JSON round trip); `may_change` lists keys, or `section.key`s, that may differ.
    A key the stored config lacks reads as its value in `defaults` (an option added since
    the run was stored, at its default, is no change)."""
    current = json.loads(json.dumps(current))
    if defaults is not None:
        stored = _filled(stored, json.loads(json.dumps(defaults)))
    allowed = set(may_change)

    def strip(config: dict, key: str) -> object:
        value = config.get(key)
        if isinstance(value, dict):
            value = {k: v for k, v in value.items() if f"{key}.{k}" not in allowed}
        return value

    keys = sorted(set(stored) | set(current))
    return [k for k in keys if k not in allowed and strip(stored, k) != strip(current, k)]


def _filled(config: dict, defaults: dict) -> dict:
    """`config` with the keys it lacks taken from `defaults`, in nested sections too."""
    out = dict(config)
    for key, value in defaults.items():
        if key not in out:
            out[key] = value
        elif isinstance(out[key], dict) and isinstance(value, dict):
            out[key] = _filled(out[key], value)
    return out

"""What the config dataclasses share: ``ConfigError``, typed fields, ``from_mapping`` and ``to_dict``.

A ``Config`` subclass is a frozen, keyword-only dataclass whose field names are a config group's
yaml keys. ``__post_init__`` converts each value to its field's annotation (lists become tuples,
nested mappings nested configs) and then runs the subclass's ``check``; every error names the
dotted key (``GROUP.name``), the value and what is allowed.
"""
from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, ClassVar

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import MissingMandatoryValue, OmegaConfBaseException

MISSING = "???"


def show(value: Any) -> str:
    """A value as yaml would print it (null, true, [0, 1]); strings bare."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {show(v)}" for k, v in value.items()) + "}"
    return str(value)


class ConfigError(ValueError):
    """``<dotted key>=<value>: <problem>``, with ``key``, ``value`` and ``problem`` as attributes."""

    def __init__(self, key: str, value: Any, problem: str):
        self.key, self.value, self.problem = key, value, problem
        super().__init__(f"{key}={show(value)}: {problem}")

    def rekey(self, old: str, new: str) -> ConfigError:
        """The same error under prefix ``new`` in place of ``old`` (a group validated at another key)."""
        if old == new or not self.key.startswith(old):
            return self
        rest = self.key[len(old):].lstrip(".")
        return ConfigError(join(new, rest) if rest[:1] != "[" else new + rest, self.value, self.problem)


def join(prefix: str, name: str | int) -> str:
    if isinstance(name, int):
        return f"{prefix}[{name}]"
    return f"{prefix}.{name}" if prefix else str(name)


def need(cfg: Config, name: str, ok: bool, allowed: str) -> None:
    """Raises ``ConfigError`` for field ``name`` of ``cfg`` unless ``ok``."""
    if not ok:
        raise ConfigError(cfg.key(name), getattr(cfg, name), allowed)


def at_least(cfg: Config, name: str, *, low: float, strict: bool = False, null: str | None = None) -> None:
    """``name`` >= ``low`` (> with ``strict``); ``null`` says what null means (None: null not allowed)."""
    value = getattr(cfg, name)
    if value is None and null is not None:
        return
    what = "an integer" if isinstance(value, int) else "a number"
    ok = value is not None and (value > low if strict else value >= low)
    need(cfg, name, ok, f"must be {what} {'>' if strict else '>='} {low}" + (f" (null: {null})" if null else ""))


def one_of(cfg: Config, name: str, choices) -> None:
    need(cfg, name, getattr(cfg, name) in choices, f"must be one of {sorted(choices)}")


def unit_interval(cfg: Config, name: str, null: str | None = None) -> None:
    """A number in [0, 1]; ``null`` says what null means (None: null not allowed)."""
    value = getattr(cfg, name)
    if value is None and null is not None:
        return
    need(cfg, name, value is not None and 0.0 <= value <= 1.0,
         "must be a number in [0, 1]" + (f" (null: {null})" if null else ""))


def fraction(cfg: Config, name: str, null: str | None = None) -> None:
    """A fraction of the schedule in (0, 1]; ``null`` says what null means (None: null not allowed)."""
    value = getattr(cfg, name)
    if value is None and null is not None:
        return
    need(cfg, name, value is not None and 0.0 < value <= 1.0,
         "must be a number in (0, 1]" + (f" (null: {null})" if null else ""))


# --- plain values out of OmegaConf ---------------------------------------------------------------

def plain(node: Any, key: str) -> Any:
    """``node`` as plain dicts / lists with interpolations resolved. A value that only a running hydra
    app can resolve (``${hydra:...}``) stays as its raw text; other failures are ``ConfigError``s."""
    if isinstance(node, DictConfig):
        return {k: resolved(node, k, join(key, k)) for k in node.keys()}
    if isinstance(node, ListConfig):
        return [resolved(node, i, join(key, i)) for i in range(len(node))]
    if isinstance(node, Mapping):
        return {k: plain(v, join(key, k)) for k, v in node.items()}
    if isinstance(node, (list, tuple)):
        return [plain(v, join(key, i)) for i, v in enumerate(node)]
    return node


def resolved(node: DictConfig | ListConfig, index: str | int, key: str) -> Any:
    """``plain(node[index])``, ``???`` for a missing value; ``key`` names it in errors."""
    try:
        return plain(node[index], key)
    except MissingMandatoryValue:
        return MISSING
    except OmegaConfBaseException as err:
        raw = OmegaConf.to_container(node, resolve=False)[index]
        if "hydra:" in str(raw):
            return raw
        raise ConfigError(key, raw, f"cannot be resolved ({type(err).__name__}: {err})") from None


# --- typed fields ------------------------------------------------------------------------------

_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string", dict: "a mapping"}


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, Mapping):
        return "a mapping"
    return {int: "an integer", float: "a number", str: "a string"}.get(type(value), type(value).__name__)


def _plural(desc: str) -> str:
    """'an integer' -> 'integers', 'a list of 2 integers' -> 'lists of 2 integers', 'a string or an integer' ->
    'strings or integers'."""
    if " or " in desc and not desc.startswith("a list"):
        return " or ".join(_plural(part) for part in desc.split(" or "))
    head, _, rest = desc.removeprefix("a ").removeprefix("an ").partition(" ")
    return f"{head}s {rest}".strip()


def describe(hint: Any) -> str:
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        return " or ".join(describe(a) for a in rest) + (" or null" if type(None) in args else "")
    if typing.get_origin(hint) is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_plural(describe(args[0]))}"
        if len(set(args)) == 1:
            return f"a list of {len(args)} {_plural(describe(args[0]))}"
        return f"a list [{', '.join(describe(a) for a in args)}]"
    if isinstance(hint, type) and issubclass(hint, Config):
        return "a mapping"
    return _NAMES.get(typing.get_origin(hint) or hint, str(hint))


def coerce(key: str, value: Any, hint: Any) -> Any:
    """``value`` as type ``hint`` (bool, int, float, str, dict, ``X | Y | None``, ``tuple[X, ...]``,
    fixed tuples, a ``Config``); ``ConfigError`` naming ``key`` when it is not one."""
    if isinstance(value, str) and value == MISSING:
        raise ConfigError(key, value, f"must be given ({describe(hint)})")
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for inner in [a for a in args if a is not type(None)]:  # the first member the value is
            try:
                return coerce(key, value, inner)
            except ConfigError as err:
                if err.key != key:
                    raise
        raise ConfigError(key, value, f"must be {describe(hint)}, not {_kind(value)}")
    if isinstance(hint, type) and issubclass(hint, Config):
        if isinstance(value, hint):
            return value
        if isinstance(value, Mapping):
            return hint.from_mapping(value, key)
    elif origin is tuple and isinstance(value, (list, tuple)):
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(join(key, i), v, args[0]) for i, v in enumerate(value))
        if len(value) == len(args):
            return tuple(coerce(join(key, i), v, a) for i, (v, a) in enumerate(zip(value, args)))
    elif hint is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    elif hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    elif hint is dict and isinstance(value, Mapping):
        return dict(value)
    elif hint in (bool, str) and isinstance(value, hint):
        return value
    raise ConfigError(key, value, f"must be {describe(hint)}, not {_kind(value)}")


def to_plain(value: Any) -> Any:
    if isinstance(value, Config):
        return value.to_dict()
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: to_plain(v) for k, v in value.items()}
    return value


class Config:
    """Base of the group dataclasses: ``GROUP`` is the dotted key the group lives at in a recipe config."""

    GROUP: ClassVar[str] = ""

    def key(self, name: str) -> str:
        return join(self.GROUP, name)

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, coerce(self.key(f.name), getattr(self, f.name), hints[f.name]))
        self.check()

    def check(self) -> None:
        """Range and consistency checks of the converted fields (subclasses)."""

    @classmethod
    def known_keys(cls, mapping: Mapping) -> list[str]:
        """The keys ``mapping`` may hold (a subclass whose settings depend on its kind narrows this)."""
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_mapping(cls, mapping: Mapping | DictConfig | None, prefix: str | None = None):
        """This config from a dict / DictConfig given at ``prefix`` (default ``GROUP``): unknown keys,
        wrong types and values out of range are ``ConfigError``s naming ``prefix.key``."""
        prefix = cls.GROUP if prefix is None else prefix
        mapping = plain(mapping, prefix) if mapping is not None else {}
        if not isinstance(mapping, Mapping):
            raise ConfigError(prefix, mapping, f"must be a mapping, not {_kind(mapping)}")
        known = cls.known_keys(mapping)
        for name, value in mapping.items():
            if name not in known:
                raise ConfigError(join(prefix, name), value, f"not a setting of {prefix or 'the config'}; "
                                                             f"known: [{', '.join(sorted(known))}]")
        try:
            return cls.build(mapping)
        except ConfigError as err:
            raise err.rekey(cls.GROUP, prefix) from None

    @classmethod
    def build(cls, mapping: dict):
        """The instance for a plain mapping of known keys (subclasses that store it otherwise)."""
        return cls(**mapping)

    def to_dict(self) -> dict:
        """Plain dict (lists, nested dicts) that ``from_mapping`` turns back into an equal config."""
        return {f.name: to_plain(getattr(self, f.name)) for f in dataclasses.fields(self)}


def from_mapping(cls: type[Config], mapping: Mapping | DictConfig | None, prefix: str | None = None) -> Config:
    """``cls.from_mapping(mapping, prefix)``: a config dataclass from a dict or DictConfig."""
    return cls.from_mapping(mapping, prefix)

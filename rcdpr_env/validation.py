"""One way to check configuration values: typed parsing, finite and integer checks,
ranges and unknown keys, each error naming the field, the value and what is allowed.

Every config entry point (system, task, goal and reference, train, scenario, CLI
overrides, the envs' constructor arguments) raises :class:`ConfigError` from these helpers
at construction, and stores the normalised value they return, so nothing that passes
validation fails later. A real number may come as a numeric string (``"5e-1"``, which
YAML 1.1 reads as a string where YAML 1.2 reads a float, becomes ``0.5``); an integer
never does (every YAML reads ``2`` as an integer, so ``"2"`` was quoted on purpose or
built by mistake): :func:`integer` refuses strings.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import yaml


class _Loader(yaml.SafeLoader):
    """YAML 1.1 safe loading, plus YAML 1.2 floats: ``1e-4`` is a float, not a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def load_yaml(text: str | Any) -> Any:
    """Safe YAML (a string or a stream) with YAML 1.2's floats: every config file and
    every ``key=value`` override is read by this one loader."""
    return yaml.load(text, Loader=_Loader)


class ConfigError(ValueError):
    """Invalid configuration; ``path`` is the dotted name of the field, e.g. system.drone.mass."""

    def __init__(self, path: str, message: str) -> None:
        super().__init__(path, message)  # both args kept so the error pickles across processes
        self.path = path
        self.message = message

    def __str__(self) -> str:
        return f"{self.path}: {self.message}"


class UnknownKeyError(ConfigError, TypeError):
    """An unknown config key. Also a ``TypeError``, what Python raises for an unexpected
    keyword argument: clients that probe an env constructor with optional keywords
    (TorchRL's ``GymEnv`` with ``frameskip``) catch that and retry without them.

    Like any ``TypeError`` it can be rebuilt from its message alone, as
    ``gymnasium.make`` does to add the env id: ``path`` is then read back from the
    ``"path: message"`` text.
    """

    def __init__(self, path: str, message: str | None = None) -> None:
        if message is None:
            head, sep, tail = path.partition(": ")
            dotted = head.replace(".", "_").isidentifier()
            path, message = (head, tail) if sep and dotted else ("", path)
        super().__init__(path, message)

    def __str__(self) -> str:
        return super().__str__() if self.path else self.message


def number(value: object, path: str) -> float:
    """A finite float from an int, a float or a numeric string (not a bool or complex)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, str, np.number)):
        raise ConfigError(path, f"must be a number, got {value!r}")
    if isinstance(value, (complex, np.complexfloating)):
        raise ConfigError(path, f"must be a real number, got {value!r}")
    try:
        result = float(value)
    except ValueError:
        raise ConfigError(path, f"must be a number, got {value!r}") from None
    if not math.isfinite(result):
        raise ConfigError(path, f"must be finite, got {result}")
    return result


def positive(value: object, path: str, allow_zero: bool = False) -> float:
    """A finite number > 0 (>= 0 with ``allow_zero``)."""
    result = number(value, path)
    if result < 0.0 or (result == 0.0 and not allow_zero):
        raise ConfigError(path, f"must be {'>= 0' if allow_zero else '> 0'}, got {result:g}")
    return result


def integer(value: object, path: str, low: int | None = None, high: int | None = None) -> int:
    """An integer in ``[low, high]`` from an int or an integral number (8.0; not 8.5, not
    the string "8")."""
    if low is not None and high is not None:
        wanted = f"an integer in {low}..{high}"
    elif low is not None or high is not None:
        wanted = f"an integer >= {low}" if low is not None else f"an integer <= {high}"
    else:
        wanted = "an integer"
    if isinstance(value, str):
        raise ConfigError(path, f"must be {wanted}, got the string {value!r}")
    try:
        result = number(value, path)
    except ConfigError:
        raise ConfigError(path, f"must be {wanted}, got {value!r}") from None
    if not result.is_integer():
        raise ConfigError(path, f"must be {wanted}, got {value!r}")
    out = int(result)
    if (low is not None and out < low) or (high is not None and out > high):
        raise ConfigError(path, f"must be {wanted}, got {out}")
    return out


def choice(value: object, options: tuple[str, ...], path: str) -> str:
    """One of ``options``."""
    if not isinstance(value, str) or value not in options:
        allowed = "{" + ", ".join(repr(option) for option in options) + "}"
        raise ConfigError(path, f"must be one of {allowed}, got {value!r}")
    return value


def boolean(value: object, path: str) -> bool:
    """``True`` or ``False`` (not ``"maybe"``, not 1)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(path, f"must be true or false, got {value!r}")
    return bool(value)


def check_keys(
    section: object,
    allowed: Iterable[str],
    path: str,
    required: Iterable[str] = (),
    note: str = "",
) -> Mapping[str, Any]:
    """``section`` as a mapping whose keys are all allowed and include ``required``; an
    unknown key raises :class:`UnknownKeyError` (``note`` is added after the key)."""
    if not isinstance(section, Mapping):
        raise ConfigError(path, f"must be a mapping, got {type(section).__name__}")
    allowed = sorted(allowed)
    for key in section:
        if key not in allowed:
            raise UnknownKeyError(
                f"{path}.{key}", f"unknown key {key!r}{note}; allowed keys: {', '.join(allowed)}"
            )
    for key in required:
        if key not in section:
            raise ConfigError(f"{path}.{key}", "required key is missing")
    return section


def store(obj: object, name: str, value: object) -> None:
    """Keep a normalised value on a frozen dataclass (in its ``__post_init__``)."""
    object.__setattr__(obj, name, value)


def parse_override(text: object, root: str = "system") -> tuple[str, Any]:
    """``"dotted.key=value"`` as ``(key, value)``, the value read by :func:`load_yaml`
    (``[x, y]``, ``5e-1``); errors name the field as ``ROOT.dotted.key``. Every CLI and
    config override is parsed here."""
    if not isinstance(text, str):
        raise ConfigError(root, f"override {text!r} must be a 'dotted.key=value' string")
    key, sep, value_text = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(root, f"override {text!r} must look like 'dotted.key=value'")
    try:
        value = load_yaml(value_text)
    except yaml.YAMLError as err:
        problem = " ".join(str(err).split())
        raise ConfigError(
            f"{root}.{key.strip()}", f"unreadable value {value_text!r} ({problem})"
        ) from None
    return key.strip(), value

"""Reading a scenario file's mappings with errors that name the field and the file."""

from typing import Any

import numpy as np

from wais_ros.core.errors import ConfigError


class Section:
    """A mapping being read, that knows its place in the file for error messages."""

    def __init__(self, data: Any, where: str, source: str) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: {where}: must be a mapping")
        self.data = data
        self.where = where
        self.source = source

    def fail(self, key: str, what: str) -> ConfigError:
        name = f"{self.where}.{key}" if self.where else key
        return ConfigError(f"{self.source}: {name}: {what}")

    def section(self, key: str) -> "Section":
        name = f"{self.where}.{key}" if self.where else key
        return Section(self.data.get(key, {}), name, self.source)

    def get(self, key: str, default: Any = None) -> Any:
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        return self.data[key]

    def number(
        self,
        key: str,
        default: float | None = None,
        low: float | None = None,
        strict: bool = False,
    ) -> float:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {value!r}")
        if not np.isfinite(value):
            raise self.fail(key, "must be finite")
        if low is not None and (value <= low if strict else value < low):
            raise self.fail(key, f"must be {'>' if strict else '>='} {low}, got {value}")
        return float(value)

    def fraction(self, key: str, default: float) -> float:
        value = self.number(key, default, 0.0)
        if value > 1.0:
            raise self.fail(key, f"must be within 0..1, got {value}")
        return value

    def integer(self, key: str, default: int | None = None) -> int:
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {value!r}")
        return value

    def text(
        self, key: str, default: str | None = None, choices: tuple[str, ...] | None = None
    ) -> str:
        value = self.get(key, default)
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"must be a non-empty string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def vector(self, key: str, size: int | None = None, default: Any = None) -> tuple[Any, ...]:
        value = self.get(key, default)
        ok = isinstance(value, list | tuple) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in value
        )
        if not ok or (size is not None and len(value) != size):
            n = f"{size} " if size is not None else ""
            raise self.fail(key, f"must be a list of {n}finite numbers, got {value!r}")
        return tuple(float(v) for v in value)

    def items(self, key: str) -> list["Section"]:
        value = self.get(key)
        name = f"{self.where}.{key}" if self.where else key
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{self.source}: {name}: must be a non-empty list")
        return [Section(v, f"{name}[{i}]", self.source) for i, v in enumerate(value)]

"""Scenario files on disk: where the shipped ones live, ``extends:`` merging, and the digest
that keys caches of recordings. :mod:`wais_ros.tools.sim.scenario` validates what these read."""

import hashlib
import sys
from pathlib import Path
from typing import Any

import yaml

from wais_ros.core.config import YamlLoader, yaml_problem
from wais_ros.core.errors import ConfigError, WaisError


def scenario_dir() -> Path:
    """The folder of the shipped scenario files (source tree, else the installed share)."""
    here = Path(__file__).resolve().parents[3] / "config" / "scenarios"
    if here.is_dir():
        return here
    return Path(sys.prefix) / "share" / "wais_ros" / "config" / "scenarios"


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file from a shipped name or a path; WaisError naming the choices if neither."""
    text = str(name_or_path)
    if text.endswith((".yaml", ".yml")) or "/" in text:
        path = Path(text)
        if not path.is_file():
            raise WaisError(f"scenario file not found: {path}")
        return path
    path = scenario_dir() / f"{text}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in scenario_dir().glob("*.yaml")))
        raise WaisError(f"unknown scenario '{text}' (known: {known})")
    return path


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` on top of ``base``: mappings merge recursively, anything else replaces."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def read_raw(path: Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    if path.resolve() in seen:
        raise ConfigError(f"{path}: extends: circular ({' -> '.join(p.name for p in seen)})")
    try:
        raw = yaml.load(path.read_text(), Loader=YamlLoader)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a scenario file must be a mapping")
    parent = raw.pop("extends", None)
    if parent is None:
        return raw
    if not isinstance(parent, str):
        raise ConfigError(f"{path}: extends: must name a scenario")
    parent_path = path.parent / f"{parent}.yaml"
    if not parent_path.is_file():
        parent_path = resolve_scenario_path(parent)
    return merge(read_raw(parent_path, (*seen, path.resolve())), raw)


def recording_digest(name_or_path: str | Path) -> str:
    """A short digest of what a recording of this scenario is made from: the scenario file
    (with what it extends) and the simulator's source. Caches of recordings key on it."""
    raw = read_raw(resolve_scenario_path(name_or_path))
    digest = hashlib.sha256(yaml.safe_dump(raw, sort_keys=True).encode())
    for source in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(source.read_bytes())
    return digest.hexdigest()[:10]

"""Node parameters: declared once as a dataclass, used by the rclpy node and by ``wais run``.

Each node's algorithm package defines its parameters as a dataclass whose fields carry a
description (``param(default, "...")``). The rclpy node declares exactly those parameters with
their defaults and descriptions; the offline tools read the same ROS 2 ``--params-file`` YAML
into the same dataclass. One params file therefore serves both paths.
"""

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar, cast

import yaml

from wais_ros.core.errors import ConfigError

T = TypeVar("T")

#: the node names a params file's sections address (the last part of a namespaced name)
NODE_NAMES = ("csi_node", "processing_node", "wifi_graph_node", "uwb_node")

_DESCRIPTION = "description"


_ITEM = "item"
_FILE_RELATIVE = "file_relative"


def param(
    default: Any, description: str, item: type | None = None, file_relative: bool = False
) -> Any:
    """A dataclass field that is a node parameter with a default and a one-line description.

    List parameters name their item type (``item=float``) so that an empty default still
    declares a typed ROS parameter. A ``file_relative`` parameter is a path that a params file
    gives relative to its own folder (a dataset config and its files travel together: from a
    clone or installed in share/wais_ros); given with ``-p``, relative to the working folder.
    """
    metadata: dict[str, str | type | bool] = {_DESCRIPTION: description}
    if file_relative:
        metadata[_FILE_RELATIVE] = True
    if isinstance(default, list):
        if item is None:
            raise TypeError("list parameters need item=")
        metadata[_ITEM] = item
        return dataclasses.field(default_factory=lambda: list(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: its name, default value, Python type and description."""

    name: str
    default: Any
    kind: type
    description: str
    item: type | None = None
    file_relative: bool = False


def parameter_specs(cls: type) -> list[ParameterSpec]:
    """The parameters a config dataclass declares, in field order."""
    specs = []
    for f in dataclasses.fields(cls):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        specs.append(
            ParameterSpec(
                f.name,
                default,
                type(default),
                f.metadata[_DESCRIPTION],
                f.metadata.get(_ITEM),
                f.metadata.get(_FILE_RELATIVE, False),
            )
        )
    return specs


def _coerce(spec: ParameterSpec, value: Any) -> Any:
    """``value`` as the spec's type, or a ConfigError naming the parameter."""
    kind = spec.kind
    if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    if kind is list:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"parameter '{spec.name}' must be a list, got {value!r}")
        if spec.item is float:
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
                raise ConfigError(f"parameter '{spec.name}' must be a list of numbers")
            return [float(v) for v in value]
        item = cast(type, spec.item)  # every list spec has one: param() requires it
        if not all(isinstance(v, item) and not isinstance(v, bool) for v in value):
            raise ConfigError(f"parameter '{spec.name}' must be a list of {item.__name__}")
        return list(value)
    if isinstance(value, kind) and not (kind is int and isinstance(value, bool)):
        return value
    raise ConfigError(f"parameter '{spec.name}' must be {kind.__name__}, got {value!r}")


def config_from_mapping(cls: type[T], values: Mapping[str, Any]) -> T:
    """Build a config dataclass from parameter values; unknown names are an error."""
    specs = {s.name: s for s in parameter_specs(cls)}
    unknown = sorted(set(values) - set(specs) - {"use_sim_time"})
    if unknown:
        named = [_with_suggestion(name, list(specs)) for name in unknown]
        raise ConfigError(f"unknown parameter(s) for {cls.__name__}: {', '.join(named)}")
    return cls(**{k: _coerce(specs[k], v) for k, v in values.items() if k in specs})


def _with_suggestion(name: str, known: list[str]) -> str:
    """``name``, with the known parameter it misspells: the fewest edits away (:func:`_edits`,
    the distance section names are checked with), at most a third of its length."""
    scored = sorted((_edits(name, k, 1), k) for k in known)
    if scored and scored[0][0] <= max(1, len(name) // 3):
        return f"{name} (did you mean {scored[0][1]}?)"
    return name


def _edits(a: str, b: str, substitution: int) -> int:
    """Optimal-string-alignment distance: insertions, deletions and swaps of neighbours cost 1,
    a substitution ``substitution``."""
    row = list(range(len(b) + 1))
    before: list[int] = []
    for i, ca in enumerate(a, 1):
        current = [i]
        for j, cb in enumerate(b, 1):
            cost = min(row[j] + 1, current[j - 1] + 1, row[j - 1] + (ca != cb) * substitution)
            if i > 1 and j > 1 and ca == b[j - 2] and a[i - 2] == cb:
                cost = min(cost, before[j - 2] + 1)
            current.append(cost)
        before, row = row, current
    return row[-1]


def _near_miss(name: str) -> str | None:
    """The node of the suite that a section name misspells, if it does.

    Compared without case, ``_`` and ``-``: the node itself, or without its ``node``, or one
    character inserted, left out or swapped; for the longer names (processing_node,
    wifi_graph_node) two such edits, substitutions included. A short name one letter off
    (``usb_node``, ``rsi_node``) is too likely another node of the user's own stack.
    """
    plain = name.lower().replace("_", "").replace("-", "")
    for node in NODE_NAMES:
        target = node.replace("_", "")
        if plain in (target, target.removesuffix("node")):
            return node
        long = len(target) >= 10
        if _edits(plain, target, 1 if long else 2) <= (2 if long else 1):
            return node
    return None


def _check_sections(path: str | Path, document: Mapping[Any, Any]) -> None:
    """ConfigError for a params file section that misspells a node of the suite (a
    ``wifi_graph_nod:`` would otherwise leave that node at its defaults without a word).

    Sections for the suite's nodes (namespaced or not), wildcards (``/**``, ``/*/csi_node``) and
    sections for other nodes (a shared params file of the user's whole stack) are accepted.
    """
    for key in document:
        name = str(key).rstrip("/").rsplit("/", 1)[-1]
        if name in NODE_NAMES or any(c in name for c in "*?"):
            continue
        node = _near_miss(name)
        if node is not None:
            meant = str(key).rstrip("/")[: -len(name)] + node
            raise ConfigError(
                f"params file {path}: section '{key}' is for no node of the suite "
                f"(did you mean {meant}?)"
            )


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e9`` and ``1.5e3`` as numbers (YAML 1.1 wants a dot and
    a signed exponent: ``1.0e+9``), as rcl reads a params file and YAML 1.2 reads any file:
    else ``wais run`` and ``wais sim`` refuse a value the live nodes take."""


YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's error in one line: what is wrong and where (its text spans several lines)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    if mark is None:
        return problem
    return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"


def _params_document(path: Path) -> dict[Any, Any]:
    """The parsed params file: a mapping of sections, or a ConfigError saying why not."""
    try:
        document = yaml.load(path.read_text(), Loader=YamlLoader) or {}
    except FileNotFoundError:
        raise ConfigError(f"params file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read params file {path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"params file {path} is not valid YAML: {yaml_problem(exc)}") from None
    if not isinstance(document, dict):
        raise ConfigError(f"params file {path} must map node names to ros__parameters")
    _check_sections(path, document)
    return document


def check_params_file(path: str | Path) -> None:
    """The checks :func:`read_params_file` makes of the whole file, for a node that rclpy gave
    it to (the same ConfigError on both paths), and what rcl's own parser refuses: a YAML alias
    (``wais run`` reads one, as older ``wais sim`` params files hold them; nodes cannot)."""
    path = Path(path)
    _params_document(path)
    events = yaml.parse(path.read_text())
    alias = next((e for e in events if isinstance(e, yaml.AliasEvent)), None)
    if alias is not None:
        line = f", line {alias.start_mark.line + 1}" if alias.start_mark else ""
        raise ConfigError(
            f"params file {path} uses a YAML alias (*{alias.anchor}{line}): ROS 2 nodes cannot "
            "read one; write the value out"
        )


def read_params_file(path: str | Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of one node in a ROS 2 params file (``/**`` entries included)."""
    path = Path(path)
    document = _params_document(path)
    merged: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        section = document.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or not isinstance(
            section.get("ros__parameters", {}), dict
        ):
            raise ConfigError(f"params file {path}: '{key}' must hold a ros__parameters mapping")
        merged.update(section.get("ros__parameters") or {})
    return merged


def paths_beside_files(
    cls: type, files: list[str | Path], node_name: str, values: Mapping[str, Any]
) -> dict[str, str]:
    """The ``file_relative`` parameters of ``cls`` among ``values`` that one of the params
    ``files`` gives as a relative path (the last file that sets one wins, as in ROS), taken
    from that file's folder; a value no file gives as it stands (a ``-p``) is left out."""
    resolved: dict[str, str] = {}
    for file in files:
        given = read_params_file(file, node_name)
        for spec in parameter_specs(cls):
            value = given.get(spec.name)
            if spec.file_relative and isinstance(value, str) and value == values.get(spec.name):
                resolved.pop(spec.name, None)
                if value and not Path(value).is_absolute():
                    resolved[spec.name] = str(Path(file).resolve().parent / value)
    return resolved


def write_params_with(base: str | Path, out: str | Path, node_name: str, **values: Any) -> Path:
    """A copy of the params file ``base`` at ``out`` with ``values`` set for one node."""
    document = yaml.safe_load(Path(base).read_text()) or {}
    section = document.setdefault(node_name, {}).setdefault("ros__parameters", {})
    section.update(values)
    Path(out).write_text(yaml.safe_dump(document, sort_keys=False))
    return Path(out)


def load_config(cls: type[T], params_file: str | Path | None, node_name: str) -> T:
    """A node's config from a params file (defaults where the file is silent or absent)."""
    if params_file is None:
        return cls()
    values = read_params_file(params_file, node_name)
    values |= paths_beside_files(cls, [params_file], node_name, values)
    return config_from_mapping(cls, values)

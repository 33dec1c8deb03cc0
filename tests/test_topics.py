"""Topic names: one module, relative for the nodes, and the same set docs/INTERFACE.md documents."""

import re
from pathlib import Path

from wais_ros.core import topics
from wais_ros.core.topics import Root, absolute

INTERFACE = Path(__file__).resolve().parents[1] / "docs" / "INTERFACE.md"


def _names() -> dict[str, str]:
    return {k: v for k, v in vars(topics).items() if k.isupper() and isinstance(v, str)}


def test_interface_md_lists_exactly_the_suites_topics_as_resolved_at_the_root():
    rows = re.findall(r"^\| `(/[^`]+)` \|", INTERFACE.read_text(), flags=re.MULTILINE)
    assert len(rows) == len(set(rows)), "a topic is listed twice"
    resolved = {absolute(name) for name in _names().values()}
    resolved.discard(Root.AOA)  # the WAIS dataset's ROS 1 name, renamed by `wais ingest`
    assert set(rows) == resolved


def test_node_names_are_relative_and_root_resolves_each():
    globals_ = {"TF", "DIAGNOSTICS", "CLOCK"}
    for key, name in _names().items():
        assert name.startswith("/") == (key in globals_), key
        assert getattr(Root, key) == "/" + name.lstrip("/"), key
    assert absolute("wais/odometry") == "/wais/odometry" and absolute("/tf") == "/tf"

"""What importing each node costs: the heavy libraries stay out of the nodes that do not use them.

scipy costs a process ~35 MB and gtsam ~41 MB (measured RSS), against a live budget of 300 MB
for the three nodes (issue 8). Each node is imported in a fresh interpreter, as it starts.
"""

import subprocess
import sys

import pytest

#: node module -> libraries its import must not load
FORBIDDEN = {
    "csi_node.node": {"scipy", "gtsam", "matplotlib", "rosbags", "mcap", "tqdm"},
    "processing_node.node": {"scipy", "gtsam", "matplotlib", "rosbags", "mcap", "tqdm"},
    "wifi_graph_node.node": {"scipy", "matplotlib", "rosbags", "mcap", "tqdm"},
    "uwb_node.node": {"scipy", "gtsam", "matplotlib", "rosbags", "mcap", "tqdm"},
}


@pytest.mark.parametrize("module", sorted(FORBIDDEN))
def test_a_node_does_not_import_what_it_does_not_use(module):
    probe = (
        f"import sys, {module}; print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}})))"
    )
    loaded = set(
        subprocess.run(
            [sys.executable, "-c", probe], capture_output=True, text=True, check=True
        ).stdout.split()
    )
    assert module.split(".")[0] in loaded
    assert loaded & FORBIDDEN[module] == set()

"""Each node starts with --ros-args, declares its parameters and stops cleanly on SIGINT."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters

from csi_node.config import CsiConfig
from processing_node.config import ProcessingConfig
from tests.node_process import subscriber_node
from wais_ros.core.config import parameter_specs
from wifi_graph_node.config import GraphConfig

BIN = Path(sys.executable).parent
NODES = {
    "csi_node": (CsiConfig, "rx_id", "test-radio"),
    "processing_node": (ProcessingConfig, "algo", "music"),
    "wifi_graph_node": (GraphConfig, "map_frame", "world"),
}


def _call(node, srv_type, name, request, timeout=20.0, attempts=4):
    """Call a (read-only) service; the request is sent again if no answer comes within
    ``timeout / attempts``: a server just started can drop the response to a client it has
    not discovered yet, although ``wait_for_service`` already returned (ros2/rclpy#1181)."""
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f"{name} not available"
    for _ in range(attempts):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout / attempts)
        if future.done():
            return future.result()
        client.remove_pending_request(future)
    raise AssertionError(f"{name} did not answer {attempts} requests in {timeout:.0f} s")


@pytest.fixture(scope="module")
def client_node():
    with subscriber_node("wais_test_client") as node:
        yield node


@pytest.mark.ros
@pytest.mark.parametrize("name", sorted(NODES))
def test_node_declares_parameters_and_stops_on_sigint(client_node, name):
    config_cls, overridden, value = NODES[name]
    proc = subprocess.Popen(
        [str(BIN / name), "--ros-args", "-p", f"{overridden}:={value}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        listed = _call(
            client_node, ListParameters, f"/{name}/list_parameters", ListParameters.Request()
        )
        specs = parameter_specs(config_cls)
        assert {s.name for s in specs} <= set(listed.result.names)
        described = _call(
            client_node,
            DescribeParameters,
            f"/{name}/describe_parameters",
            DescribeParameters.Request(names=[s.name for s in specs]),
        )
        for spec, descriptor in zip(specs, described.descriptors, strict=True):
            assert descriptor.description == spec.description
        got = _call(
            client_node,
            GetParameters,
            f"/{name}/get_parameters",
            GetParameters.Request(names=[overridden]),
        )
        assert got.values[0].string_value == value
    finally:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "Traceback" not in out

"""csi_node when its clock jumps back (``use_sim_time`` with ``wais replay --loop``, a wall clock
stepped back): the frames waiting for packets are published, assembly starts again, said once.

Each test failed before: a frame opened before the jump waited until the clock came back to it.
"""

import logging
import socket
import threading
import time

import numpy as np

from csi_node.config import CsiConfig
from csi_node.ingest import CsiIngest
from csi_node.sources import UdpSource
from tests.csi.packets import payload

S = 10**9


def _four_core_frame(seq, stamp_ns, mac=b"\x02\x00\x00\x00\x00\x0a", cores=range(4)):
    words = np.full(256, 0x01000000, dtype=np.uint32)
    return [(stamp_ns + c, payload(words, mac=mac, seq=seq, core=c)) for c in cores]


def _opened(stamp_ns):
    """A complete frame (seq 2: the transmitter sends 4 pairs), then seq 3 waiting for 2 more."""
    return _four_core_frame(2, stamp_ns) + _four_core_frame(3, stamp_ns + 10**7, cores=[0, 1])


def _feed(ingest, packets):
    return ingest.packets([s for s, _ in packets], [p for _, p in packets])


def test_csi_node_starts_assembly_afresh_when_its_clock_jumps_back(caplog):
    ingest = CsiIngest(CsiConfig())
    other = b"\x02\x00\x00\x00\x00\x0b"
    with caplog.at_level(logging.WARNING, logger="csi_node"):
        assert len(_feed(ingest, _four_core_frame(1, 100 * S - 10**7) + _opened(100 * S))) == 2
        # use_sim_time and `wais replay --loop`: the ROS clock, and the packets' stamps, go back
        back = _feed(ingest, _four_core_frame(7, 10 * S, mac=other, cores=[0]))
        assert [(f.seq, f.stamp_ns) for f in back] == [(3, 100 * S + 10**7)]
        assert [f.seq for f in ingest.expire(11 * S)] == [7]  # time-outs on the new clock
        # a second jump back inside one batch of packets: the frame before it closes first
        packets = _four_core_frame(4, 20 * S, cores=[0]) + _four_core_frame(
            8, 1 * S, mac=other, cores=[0]
        )
        assert [f.seq for f in _feed(ingest, packets)] == [4, 8]
    counts = ingest.snapshot()
    assert counts["restarts_on_time_jump"] == 2 and counts["frames_incomplete"] == 2
    assert not any(k.startswith("dropped/") for k in counts)
    warned = [r for r in caplog.records if "CSI packet stamps jumped back 90.0 s" in r.getMessage()]
    assert len(warned) == 1 and warned[0].levelno == logging.WARNING


def test_csi_node_closes_waiting_frames_when_its_clock_jumps_back_with_no_packet():
    ingest = CsiIngest(CsiConfig())
    _feed(ingest, _four_core_frame(1, 100 * S - 10**7) + _opened(100 * S))
    assert ingest.expire(100 * S + 2 * 10**7) == []  # within frame_timeout: still waiting
    assert [f.seq for f in ingest.expire(10 * S)] == [3]  # the clock went back 90 s
    assert ingest.snapshot()["restarts_on_time_jump"] == 1


def test_the_udp_source_publishes_a_waiting_frame_when_the_clock_jumps_back():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    config = CsiConfig(bind_address="127.0.0.1", port=port)
    ingest = CsiIngest(config)
    clock = [100 * S]
    source = UdpSource(config, ingest, lambda: clock[0])
    published, stop = [], threading.Event()
    thread = threading.Thread(target=source.run, args=(published.extend, stop))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        thread.start()
        for _, packet in _four_core_frame(1, 0) + _opened(0):
            sender.sendto(packet, source.address)
        deadline = time.monotonic() + 10
        while len(published) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)  # the frame of seq 3 waits: the clock stands still
        assert [f.seq for f in published] == [1, 2]
        clock[0] = 10 * S  # stepped back, and no packet comes
        while len(published) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert [f.seq for f in published] == [1, 2, 3]
    finally:
        stop.set()
        thread.join(timeout=5)
        sender.close()

"""Faults in recordings and captures: a killed or disk-full writer, recovery, damaged pcap and
pcapng records, ingests that write nothing (issue 15). Nothing half-written passes for complete.
"""

import errno
import logging
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.faults import SHARED_PCAP, WAIS, full_disk, odom, write_odom
from wais_ros.core.bags.io import INCOMPLETE, BagWriter, read_messages, read_raw, topics_of
from wais_ros.core.bags.kit import RosbagsKit
from wais_ros.core.bags.recover import recover
from wais_ros.core.errors import WaisError
from wais_ros.core.measurements import OdometrySample
from wais_ros.core.messages import odometry_msg
from wais_ros.tools.cli.main import main

ODOM = "nav_msgs/msg/Odometry"


def _killed_writer(path: Path, n: int, backwards: bool = False) -> None:
    """A process that writes ``n`` odometry messages (stamps going ``backwards`` if asked) and is
    SIGKILLed before closing."""
    script = textwrap.dedent(
        f"""
        import os, signal
        import numpy as np
        from wais_ros.core.bags.io import BagWriter
        from wais_ros.core.bags.kit import RosbagsKit
        from wais_ros.core.measurements import OdometrySample
        from wais_ros.core.messages import odometry_msg
        kit = RosbagsKit()
        writer = BagWriter({str(path)!r}).__enter__()
        for i in (reversed(range({n})) if {backwards} else range({n})):
            s = 1_000_000_000 + i * 20_000_000
            o = OdometrySample(s, np.array([0.01 * i, 0.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]))
            writer.write("/odom", "nav_msgs/msg/Odometry", s, odometry_msg(kit, o))
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr


def _unfinished_warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if "was not closed" in r.getMessage()]


def test_an_unfinished_recording_is_read_with_one_warning_and_recover_completes_it(
    tmp_path, capsys, caplog
):
    bag = tmp_path / "killed"
    _killed_writer(bag, 5000)  # ~3 MB: some chunks reached the file, the last one did not
    assert (bag / INCOMPLETE).exists() and not (bag / "metadata.yaml").exists()
    with caplog.at_level(logging.WARNING):
        stamps = [m.stamp_ns for m in read_messages(bag)]
        assert topics_of(bag) == {"/odom": ODOM}
        assert [m.stamp_ns for m in read_messages(bag, ["/odom"])] == stamps
    assert 1000 < len(stamps) < 5000  # every closed chunk, in order, without the torn end
    assert stamps == [odom(i)[0] for i in range(len(stamps))]
    said = _unfinished_warnings(caplog)
    assert len(said) == 1 and f"read {len(stamps)} messages" in said[0], said
    assert f"`wais recover {bag}`" in said[0]
    with pytest.raises(WaisError, match=r"already exists: .*killed \(an unfinished recording"):
        BagWriter(bag)  # what a re-run into a killed run's output says
    assert main(["recover", str(bag)]) == 0
    assert "recovered" in capsys.readouterr().out
    assert [m.stamp_ns for m in read_messages(bag)] == stamps
    assert sorted(f.name for f in bag.iterdir()) == ["killed.mcap", "metadata.yaml"]
    assert not (tmp_path / ".killed.recovering").exists()
    assert main(["recover", str(bag)]) == 2  # complete now: nothing to recover
    assert "is a complete recording: nothing to recover" in capsys.readouterr().err
    not_mcap = tmp_path / "notes.txt"
    not_mcap.write_text("x")
    assert main(["recover", str(not_mcap)]) == 2
    assert "is not an .mcap file" in capsys.readouterr().err


def _killed_copy(source: Path, path: Path) -> None:
    """A process that copies ``source`` message by message and is SIGKILLed before closing."""
    script = textwrap.dedent(
        f"""
        import os, signal
        from wais_ros.core.bags.io import BagWriter, read_raw
        writer = BagWriter({str(path)!r}).__enter__()
        for topic, msgtype, stamp, raw in read_raw({str(source)!r}):
            writer.write_raw(topic, msgtype, stamp, raw)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr


def test_wais_run_reads_an_unfinished_recording_as_its_repair_would(tmp_path):
    sim = tmp_path / "sim"
    assert main(["sim", "--scenario", "small", "--duration", "8", "--out", str(sim)]) == 0
    killed, repaired = tmp_path / "killed", tmp_path / "repaired"
    _killed_copy(sim, killed)
    recover(killed, repaired)
    params = str(sim / "params.yaml")
    runs = {}
    for name, bag in (("torn", killed), ("repaired", repaired)):
        out = tmp_path / f"run-{name}"
        runs[name] = subprocess.run(
            [*WAIS, "run", str(bag), "--params", params, "--out", str(out), "--quiet"],
            capture_output=True,
            text=True,
        )
        assert runs[name].returncode == 0, runs[name].stderr
    warned = [line for line in runs["torn"].stderr.splitlines() if "was not closed" in line]
    assert len(warned) == 1 and "read " in warned[0] and "`wais recover" in warned[0]
    assert "was not closed" not in runs["repaired"].stderr
    assert "CSI frames" in runs["torn"].stdout
    torn = [raw for t, _, _, raw in read_raw(tmp_path / "run-torn") if t == "/wais/odometry"]
    whole = [raw for t, _, _, raw in read_raw(tmp_path / "run-repaired") if t == "/wais/odometry"]
    assert torn and torn == whole  # the same messages, read the one way or the other


def test_an_unfinished_recording_out_of_time_order_is_read_by_time(tmp_path):
    bag = tmp_path / "killed"
    _killed_writer(bag, 5000, backwards=True)
    stamps = [m.stamp_ns for m in read_messages(bag)]
    assert len(stamps) > 1000 and stamps == sorted(stamps)
    assert stamps[-1] == odom(4999)[0]  # the first written, the latest in time


def test_recover_a_bare_mcap_file_and_refuse_what_has_nothing(tmp_path):
    bag = tmp_path / "killed"
    _killed_writer(bag, 5000)
    target, counts = recover(bag / "killed.mcap", tmp_path / "copy")
    assert target == tmp_path / "copy" and counts["/odom"] > 1000
    assert len(list(read_messages(target))) == counts["/odom"]
    small = tmp_path / "small"
    _killed_writer(small, 10)  # its only chunk was never written
    with pytest.raises(WaisError, match="nothing readable"):
        recover(small)
    assert small.exists()  # left as it was
    with pytest.raises(WaisError, match="not found"):
        recover(tmp_path / "absent")


def test_a_failed_write_leaves_no_output_and_one_line(tmp_path, monkeypatch):
    from rosbags.rosbag2 import Writer

    bag, real_write = tmp_path / "full", Writer.write

    def disk_fills(self, connection, timestamp, data):
        if sum(self.counts.values()) >= 20:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_write(self, connection, timestamp, data)

    monkeypatch.setattr(Writer, "write", disk_fills)
    with pytest.raises(WaisError, match=f"cannot write recording {bag}: .*No space left"):
        write_odom(bag)
    assert not bag.exists()  # nothing half-written passes for complete (and no re-run blocked)


def test_enospc_at_close_removes_the_output(tmp_path, monkeypatch):
    from rosbags.rosbag2 import Writer

    def full(self):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Writer, "close", full)
    with pytest.raises(WaisError, match=r"cannot write recording .*No space left"):
        write_odom(tmp_path / "bag")
    assert not (tmp_path / "bag").exists()


def test_keep_partial_leaves_a_marked_recording(tmp_path):
    bag = tmp_path / "partial"
    with pytest.raises(RuntimeError), BagWriter(bag, keep_partial=True) as writer:
        writer.write("/odom", ODOM, *_odom_msg(0))
        raise RuntimeError("stop")
    assert (bag / INCOMPLETE).exists()
    with pytest.raises(WaisError, match=r"nothing readable in .*no complete chunk"):
        list(read_messages(bag))  # its only chunk was still in memory


def _odom_msg(i: int) -> tuple[int, object]:
    stamp, sample = odom(i)
    return stamp, odometry_msg(RosbagsKit(), sample)


# --- captures: resynchronise after a damaged record; ingest writes nothing for nothing -----

RECORD = 16 + 1084  # every record of the shared capture


def _frames_of(path: Path) -> tuple[list, dict]:
    from csi_node.config import CsiConfig
    from csi_node.ingest import CsiIngest
    from csi_node.pcap import PcapReader
    from csi_node.sources import capture_frames

    ingest = CsiIngest(CsiConfig())
    frames = list(capture_frames(PcapReader(path, 5500, ingest.counters), ingest))
    return frames, ingest.counters.dropped()


@pytest.mark.parametrize("length", [10**8, 1084 + 100, 70000])
def test_a_corrupt_record_length_resynchronises(tmp_path, length):
    data = bytearray(SHARED_PCAP.read_bytes())
    struct.pack_into("<I", data, 24 + 10 * RECORD + 8, length)  # the 11th record's length
    bad = tmp_path / "bad.pcap"
    bad.write_bytes(bytes(data))
    frames, dropped = _frames_of(bad)
    assert 290 <= len(frames) <= 292, dropped  # not 10: the 12th record on are read
    assert set(dropped) == {"capture/corrupt_record"}
    whole, _ = _frames_of(SHARED_PCAP)
    kept = {f.stamp_ns for f in frames}
    assert {f.stamp_ns for f in whole[12:]} <= kept


def _block(kind: int, body: bytes) -> bytes:
    body += b"\0" * (-len(body) % 4)
    return struct.pack("<II", kind, len(body) + 12) + body + struct.pack("<I", len(body) + 12)


def _pcapng(interfaces: list[bytes], frames: list[tuple[int, int, bytes]]) -> bytes:
    out = _block(0x0A0D0D0A, struct.pack("<IHHq", 0x1A2B3C4D, 1, 0, -1))
    out += b"".join(_block(1, body) for body in interfaces)
    for iface, stamp_ns, frame in frames:
        ticks = stamp_ns // 1000
        head = struct.pack("<IIIII", iface, ticks >> 32, ticks & 0xFFFFFFFF, len(frame), len(frame))
        out += _block(6, head + frame)
    return out


def _ethernet_frames() -> list[tuple[int, bytes]]:
    data, out = SHARED_PCAP.read_bytes(), []
    for offset in range(24, len(data), RECORD):
        sec, usec, n, _ = struct.unpack_from("<IIII", data, offset)
        out.append((sec * 10**9 + usec * 1000, data[offset + 16 : offset + 16 + n]))
    return out


def test_pcapng_with_an_empty_interface_block_and_a_damaged_block(tmp_path):
    frames = _ethernet_frames()[:40]
    ethernet = struct.pack("<HHI", 1, 0, 65535)
    packets = [(0, s, f) for s, f in frames[:20]] + [(1, s, f) for s, f in frames[20:]]
    capture = bytearray(_pcapng([ethernet, b""], packets))  # interface 1: an empty block
    path = tmp_path / "a.pcapng"
    path.write_bytes(bytes(capture))
    kept, dropped = _frames_of(path)
    assert len(kept) == 20  # the packets on interface 0
    assert dropped == {"capture/empty_interface_block": 1, "capture/unknown_interface": 20}
    # a damaged block length: the block is skipped, the read goes on at the next whole block
    capture = bytearray(_pcapng([ethernet], [(0, s, f) for s, f in frames]))
    first_epb = capture.index(struct.pack("<I", 6))
    struct.pack_into("<I", capture, first_epb + 4 + 5 * (12 + 20 + 1084), 10**6)
    path.write_bytes(bytes(capture))
    kept, dropped = _frames_of(path)
    assert 38 <= len(kept) <= 39 and dropped == {"capture/corrupt_block": 1}


def _header_only(path: Path) -> Path:
    path.write_bytes(SHARED_PCAP.read_bytes()[:24])
    return path


def test_ingest_of_a_header_only_capture_writes_nothing_and_says_so(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["ingest", str(_header_only(tmp_path / "h.pcap")), "--out", str(out)]) == 2
    assert "no CSI frame" in capsys.readouterr().err
    assert not out.exists()


def test_a_failed_ingest_leaves_nothing_that_blocks_the_re_run(tmp_path, monkeypatch, capsys):
    import wais_ros.tools.cli.ingest as ingest

    def broken(*_args):
        raise WaisError("the capture went away")

    out = tmp_path / "out"
    monkeypatch.setattr(ingest, "ingest_capture", broken)
    assert main(["ingest", str(SHARED_PCAP), "--out", str(out)]) == 2
    assert not out.exists()
    monkeypatch.undo()
    assert main(["ingest", str(SHARED_PCAP), "--out", str(out)]) == 0
    assert "/csi 293" in capsys.readouterr().out


@pytest.mark.ros
def test_a_sigkilled_wais_record_replays_with_a_warning_and_is_recovered(tmp_path):
    source, copy = tmp_path / "source", tmp_path / "copy"
    write_odom(source, n=5000)
    recorder = subprocess.Popen(
        [*WAIS, "record", str(copy), "--topics", "/odom"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        replay = subprocess.run(
            [*WAIS, "replay", str(source), "--rate", "50", "--wait-for", "/odom"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert replay.returncode == 0, replay.stderr
        time.sleep(1.0)
    finally:
        recorder.kill()
        recorder.communicate(timeout=30)
    run = subprocess.run(
        [*WAIS, "replay", str(copy), "--rate", "100"], capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stderr
    warned = run.stderr.strip().splitlines()
    assert len(warned) == 1 and f"{copy} was not closed" in warned[0], run.stderr
    n = int(warned[0].split("read ")[1].split()[0])
    assert f"replayed {n} messages" in run.stdout and n > 1000
    recovered = subprocess.run([*WAIS, "recover", str(copy)], capture_output=True, text=True)
    assert recovered.returncode == 0, recovered.stderr
    stamps = [m.stamp_ns for m in read_messages(copy)]
    assert len(stamps) == n and stamps == sorted(stamps)


@pytest.fixture
def tiny_disk(tmp_path):
    """A 512 kB disk: a tmpfs (root), a tmpfs in a user namespace, or injected ENOSPC."""
    with full_disk(tmp_path / "disk") as disk:
        yield disk


@pytest.mark.ros
def test_wais_record_on_a_full_disk_is_one_line_and_keeps_what_it_had(tmp_path, tiny_disk):
    source, copy = tmp_path / "source", tiny_disk.path / "copy"
    write_odom(source, n=3000)
    recorder = subprocess.Popen(
        tiny_disk.wais("record", str(copy), "--topics", "/odom"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        subprocess.run(
            [*WAIS, "replay", str(source), "--rate", "50", "--wait-for", "/odom"],
            capture_output=True,
            timeout=120,
        )
        _, err = recorder.communicate(timeout=30)
    finally:
        recorder.kill()
    assert recorder.returncode == 2, err
    assert "Traceback" not in err and "No space left on device" in err
    assert f"`wais recover {copy}`" in err
    assert (tiny_disk.seen / "copy" / INCOMPLETE).exists()


@pytest.mark.ros
def test_wais_record_hung_up_by_its_terminal_closes_the_recording(tmp_path):
    out = tmp_path / "out"
    recorder = subprocess.Popen(
        [*WAIS, "record", str(out), "--topics", "/odom"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    assert "recording /odom" in recorder.stdout.readline()
    recorder.send_signal(signal.SIGHUP)
    log, _ = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, log
    assert (out / "metadata.yaml").exists() and not (out / INCOMPLETE).exists()


@pytest.mark.ros
def test_wais_record_to_an_unwritable_place_is_one_line():
    proc = subprocess.run(
        [*WAIS, "record", "/proc/wais-rec", "--topics", "/odom", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "cannot write recording /proc/wais-rec" in proc.stderr
    assert "recover" not in proc.stderr  # nothing was started, nothing to recover


def test_recover_rebuilds_a_type_it_does_not_know_from_the_recordings_schema(tmp_path):
    bag = tmp_path / "custom"
    script = textwrap.dedent(
        f"""
        import os, signal
        from rosbags.typesys import get_types_from_msg
        from wais_ros.core.bags.io import BagWriter
        from wais_ros.core.bags.types import ros2_typestore
        store = ros2_typestore()
        store.register(get_types_from_msg("int32 n\\nstring note", "wais_test/msg/Ping"))
        writer = BagWriter({str(bag)!r}, store=store).__enter__()
        Ping = store.types["wais_test/msg/Ping"]
        for i in range(40000):
            writer.write("/ping", "wais_test/msg/Ping", 1000 + i, Ping(n=i, note="x" * 20))
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    _, counts = recover(bag)
    messages = list(read_messages(bag))  # readable with the type from the recording itself
    assert len(messages) == counts["/ping"] > 10000
    assert [m.msg.n for m in messages[:3]] == [0, 1, 2]


def test_a_failed_ros1_bag_is_removed(tmp_path):
    from wais_ros.core.bags.io import Ros1BagWriter
    from wais_ros.tools.sim.recording import Ros1Kit

    bag = tmp_path / "x.bag"
    with pytest.raises(RuntimeError), Ros1BagWriter(bag) as writer:
        stamp, sample = odom(0)
        writer.write("/odom", ODOM, stamp, odometry_msg(Ros1Kit(), sample))
        raise RuntimeError("stop")
    assert not bag.exists()


def test_an_ingest_that_fills_the_disk_leaves_no_output(tmp_path, monkeypatch, capsys):
    from rosbags.rosbag2 import Writer

    real_write = Writer.write

    def disk_fills(self, connection, timestamp, data):
        if sum(self.counts.values()) >= 100:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_write(self, connection, timestamp, data)

    monkeypatch.setattr(Writer, "write", disk_fills)
    out = tmp_path / "out"
    assert main(["ingest", str(SHARED_PCAP), "--out", str(out)]) == 2
    assert f"cannot write recording {out}: [Errno 28] No space left" in capsys.readouterr().err
    assert not out.exists()


def test_a_message_its_type_cannot_hold_is_one_line_and_no_output(tmp_path):
    bag = tmp_path / "far"
    stamp, sample = odom(0)
    far = OdometrySample(2**31 * 10**9, sample.position, sample.orientation)  # 2038 and after
    said = r"cannot write recording .*/odom message at .*holds a"
    with pytest.raises(WaisError, match=said), BagWriter(bag) as writer:
        writer.write("/odom", ODOM, stamp, odometry_msg(RosbagsKit(), sample))
        writer.write("/odom", ODOM, far.stamp_ns, odometry_msg(RosbagsKit(), far))
    assert not bag.exists()

"""One filled-in instance of every rf_msgs message, as rosbags dataclasses."""

import numpy as np
from rosbags.typesys.store import Typestore


def rf_msgs_samples(store: Typestore, header_type: str = "std_msgs/msg/Header") -> dict:
    """``{msgtype: message}`` with every field set to a value other than its default."""
    t = store.types
    Time = t["builtin_interfaces/msg/Time"]
    Header = t[header_type]
    rng = np.random.default_rng(3)

    def header(i: int):
        stamp = Time(sec=1_700_000_000 + i, nanosec=1000 * i + 7)
        if "seq" in Header.__dataclass_fields__:  # ROS 1 headers carry a sequence number
            return Header(seq=i, stamp=stamp, frame_id=f"frame{i}")
        return Header(stamp=stamp, frame_id=f"frame{i}")

    mac = np.array([0x00, 0x11, 0x32, 0xAB, 0xCD, 0xEF], dtype=np.uint8)
    n = 234 * 4 * 1
    station = t["rf_msgs/msg/Station"](header=header(3), mac=mac, channel=42, rssi=-51)
    estimate = t["rf_msgs/msg/AccessPointEstimate"](
        txmac=mac,
        position=t["geometry_msgs/msg/Point"](x=1.5, y=-2.25, z=2.0),
        covariance=np.arange(9, dtype=np.float64) / 10.0,
        n_bearings=321,
    )
    wall = t["rf_msgs/msg/Wall"](
        id="w1",
        a=0.6,
        b=-0.8,
        c=2.5,
        start=t["geometry_msgs/msg/Point"](x=1.0, y=4.0, z=0.0),
        end=t["geometry_msgs/msg/Point"](x=5.0, y=7.0, z=0.0),
        sigma=0.04,
    )
    return {
        "rf_msgs/msg/Wifi": t["rf_msgs/msg/Wifi"](
            header=header(1),
            ap_id=3,
            txmac=mac,
            chan=42,
            n_sub=234,
            n_rows=4,
            n_cols=1,
            bw=80,
            mcs=7,
            rssi=-47,
            fc=0x88,
            seq_num=65535,
            csi_real=rng.standard_normal(n),
            csi_imag=rng.standard_normal(n),
            rx_id="radio0",
            msg_id=12,
        ),
        "rf_msgs/msg/Bearing": t["rf_msgs/msg/Bearing"](
            header=header(2),
            ap_id=3,
            txmac=mac,
            n_tx=1,
            n_rx=4,
            seq=17,
            rssi=np.array([-47, -49, -50, -48], dtype=np.int32),
            aoa=np.array([0.75, -2.0]),
        ),
        "rf_msgs/msg/Station": station,
        "rf_msgs/msg/AccessPoints": t["rf_msgs/msg/AccessPoints"](
            header=header(4), aps=[station, station]
        ),
        "rf_msgs/msg/AccessPointEstimate": estimate,
        "rf_msgs/msg/AccessPointMap": t["rf_msgs/msg/AccessPointMap"](
            header=header(5), aps=[estimate]
        ),
        "rf_msgs/msg/BearingQuality": t["rf_msgs/msg/BearingQuality"](
            header=header(6),
            txmac=mac,
            confidence=0.93,
            sigma=0.05,
            n_packets=20,
            calibrated=True,
            elevation=0.41,
            elevation_sigma=0.03,
        ),
        "rf_msgs/msg/UwbCir": t["rf_msgs/msg/UwbCir"](
            header=header(7),
            anchor_id="A1",
            tag_id="T0",
            sample_period=1.0 / (2.0 * 499.2e6),
            first_path_index=745.3125,
            cir_real=rng.standard_normal(1016),
            cir_imag=rng.standard_normal(1016),
        ),
        "rf_msgs/msg/UwbRange": t["rf_msgs/msg/UwbRange"](
            header=header(8),
            anchor_id="A1",
            tag_id="T0",
            range=2.693148,
            range_sigma=0.05,
            anchor_position=t["geometry_msgs/msg/Point"](x=7.76, y=8.1, z=1.2),
            reflection_excess=np.array([0.9, 2.1]),
            reflection_power=np.array([-3.5, -11.0]),
        ),
        "rf_msgs/msg/Wall": wall,
        "rf_msgs/msg/WallMap": t["rf_msgs/msg/WallMap"](header=header(9), walls=[wall, wall]),
    }

"""A small world made from geometry for the graph's tests and benchmark.

A robot drives laps of an office floor (straight legs, turns on the spot), APs hang near the
ceiling, the radio measures the azimuth of each AP in its own frame (plus noise and outliers),
and the odometry integrates the true motion with a scale error, a gyro bias and a random walk.
Nothing here knows what the graph will estimate.
"""

import itertools
from dataclasses import dataclass, field

import numpy as np

from processing_node import estimator
from wais_ros.core.geometry import (
    azimuth_in_frame,
    pose_from_xyzrpy,
    pose_matrix,
    quaternion_from_yaw,
)
from wais_ros.core.measurements import AccessPointEstimate, BearingMeasurement, OdometrySample

NS = 1_000_000_000

#: an office loop: the outer corridor, then through the middle (metres)
OFFICE_ROUTE = [(0, 0), (30, 0), (30, 20), (0, 20), (0, 0), (15, 0), (15, 20), (0, 20), (0, 0)]
OFFICE_APS = [(5.0, 5.0, 2.5), (25.0, 4.0, 2.8), (24.0, 16.0, 2.4), (7.0, 15.0, 2.6)]
#: a long corridor: out and back, APs off to the sides
CORRIDOR_ROUTE = [(0, 0), (60, 0), (60, 2), (0, 2), (0, 0)]
CORRIDOR_APS = [(10.0, 5.0, 2.5), (30.0, -4.0, 2.5), (50.0, 5.0, 2.5)]


@dataclass
class World:
    truth: list[OdometrySample]
    odom: list[OdometrySample]
    bearings: list[BearingMeasurement]
    aps: list[AccessPointEstimate]
    radio_pose: list[float]
    extra: dict = field(default_factory=dict)


def _mac(i: int) -> bytes:
    return bytes([0x02, 0x00, 0x00, 0x00, 0x00, i + 1])


def _true_motion(route, duration_s, speed, turn_rate, rate_hz):
    """Stamps, (x, y, yaw) of the robot driving the route in laps, turning on the spot."""
    legs = []
    heading = np.arctan2(route[1][1] - route[0][1], route[1][0] - route[0][0])
    for a, b in itertools.pairwise(route):
        direction = np.arctan2(b[1] - a[1], b[0] - a[0])
        turn = (direction - heading + np.pi) % (2 * np.pi) - np.pi
        legs.append(("turn", np.array(a, float), heading, turn))
        legs.append(
            ("drive", np.array(a, float), direction, float(np.hypot(b[0] - a[0], b[1] - a[1])))
        )
        heading = direction
    n = int(duration_s * rate_hz)
    stamps = np.arange(n) / rate_hz
    xyyaw = np.zeros((n, 3))
    leg, progress = 0, 0.0
    dt = 1.0 / rate_hz
    for i in range(n):
        kind, start, yaw0, amount = legs[leg % len(legs)]
        if kind == "turn":
            step = turn_rate * dt
            progress = min(progress + step, abs(amount))
            xyyaw[i] = [start[0], start[1], yaw0 + np.sign(amount) * progress]
            done = progress >= abs(amount)
        else:
            progress = min(progress + speed * dt, amount)
            xyyaw[i] = [
                start[0] + progress * np.cos(yaw0),
                start[1] + progress * np.sin(yaw0),
                yaw0,
            ]
            done = progress >= amount
        if done:
            leg, progress = leg + 1, 0.0
    return stamps, xyyaw


def make_world(
    seed: int = 0,
    duration_s: float = 300.0,
    route=None,
    ap_positions=None,
    speed: float = 0.6,
    turn_rate: float = 0.6,
    odom_rate: float = 20.0,
    bearing_period_s: float = 0.5,
    bearing_sigma_deg: float = 5.0,
    outlier_fraction: float = 0.0,
    scale_error: float = 0.01,
    yaw_bias_deg_per_min: float = 2.0,
    walk_sigma: float = 0.01,
    yaw_walk_sigma: float = 0.0005,
    three_d: bool = False,
    jump_at_s: float | None = None,
    jump_m: tuple = (1.5, -1.0, 0.0),
    radio_pose: tuple = (0.1, 0.0, 0.4, 0.0, 0.0, 0.3),
    covariance: str = "growing",
    start_offset: tuple = (2.0, 3.0, 0.2),
    elevations: bool = False,
) -> World:
    """A run through a floor: truth, drifting odometry and noisy bearings, all from geometry."""
    rng = np.random.default_rng(seed)
    route = OFFICE_ROUTE if route is None else route
    ap_positions = OFFICE_APS if ap_positions is None else ap_positions
    stamps, xyyaw = _true_motion(route, duration_s, speed, turn_rate, odom_rate)
    # the robot starts somewhere in the map: map == odom at the first pose (REP-105)
    ox, oy, oyaw = start_offset
    c, s = np.cos(oyaw), np.sin(oyaw)
    world_xy = np.stack(
        [ox + c * xyyaw[:, 0] - s * xyyaw[:, 1], oy + s * xyyaw[:, 0] + c * xyyaw[:, 1]], axis=1
    )
    world_yaw = xyyaw[:, 2] + oyaw
    aps = [
        AccessPointEstimate(
            _mac(i), np.array([ox + c * x - s * y, oy + s * x + c * y, z]), np.eye(3) * 0.0
        )
        for i, (x, y, z) in enumerate(ap_positions)
    ]
    stamp_ns = (stamps * NS).astype(np.int64) + 10 * NS
    truth, odom = [], []
    # odometry: integrate the true body-frame increments, corrupted
    yaw_bias = np.radians(yaw_bias_deg_per_min) / 60.0
    pos = np.array([world_xy[0, 0], world_xy[0, 1], 0.0])
    yaw = world_yaw[0]
    roll = pitch = 0.0
    travelled = 0.0
    for i in range(len(stamps)):
        if i > 0:
            dx, dy = world_xy[i] - world_xy[i - 1]
            forward = np.cos(world_yaw[i - 1]) * dx + np.sin(world_yaw[i - 1]) * dy
            dyaw = (world_yaw[i] - world_yaw[i - 1] + np.pi) % (2 * np.pi) - np.pi
            dt = stamps[i] - stamps[i - 1]
            moved = abs(forward) > 1e-9 or abs(dyaw) > 1e-9
            step = forward * (1.0 + scale_error)
            if moved:
                step += rng.normal(0.0, walk_sigma * np.sqrt(abs(forward) + 1e-3))
                dyaw = dyaw + yaw_bias * dt + rng.normal(0.0, yaw_walk_sigma)
            travelled += abs(forward)
            yaw += dyaw
            pos[:2] += step * np.array([np.cos(yaw), np.sin(yaw)])
            if three_d and moved:
                pos[2] += rng.normal(0.0, 0.002)
                roll = 0.98 * roll + rng.normal(0.0, 0.002)
                pitch = 0.98 * pitch + rng.normal(0.0, 0.002)
        if jump_at_s is not None and abs(stamps[i] - jump_at_s) < 0.5 / odom_rate:
            pos += np.asarray(jump_m, dtype=float)
        q = quaternion_from_yaw(world_yaw[i])
        truth.append(
            OdometrySample(int(stamp_ns[i]), np.array([*world_xy[i], 0.0]), q, frame_id="map")
        )
        if three_d:
            from scipy.spatial.transform import Rotation

            oq = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()
        else:
            oq = quaternion_from_yaw(yaw)
        # the message covariance grows with the distance travelled (as VIO/wheel stacks publish)
        d = travelled + 1e-3
        if covariance in ("growing", "scaled"):
            cov = np.diag(
                [0.015**2 * d, 0.015**2 * d, 0.005**2 * d, 1e-6 * d, 1e-6 * d, 0.005**2 * d]
            )
            if covariance == "scaled":  # and a VIO's scale uncertainty, growing with distance
                cov[:2, :2] += np.eye(2) * (scale_error * d) ** 2
        else:
            cov = np.zeros((6, 6))
        odom.append(
            OdometrySample(
                int(stamp_ns[i]),
                pos.copy(),
                oq,
                covariance=cov,
                frame_id="odom",
                child_frame_id="base_link",
            )
        )
    radio = pose_from_xyzrpy(list(radio_pose))
    bearings = []
    sigma = np.radians(bearing_sigma_deg)
    period_ns = int(bearing_period_s * NS)
    for j, ap in enumerate(aps):
        t = stamp_ns[0] + (j * period_ns) // len(aps) + period_ns
        while t < stamp_ns[-1]:
            i = int(np.searchsorted(stamp_ns, t))
            i = min(i, len(stamp_ns) - 1)
            T = pose_matrix(truth[i].position, truth[i].orientation) @ radio
            true_aoa = azimuth_in_frame(T, ap.position)
            if rng.random() < outlier_fraction:
                aoa = rng.uniform(-np.pi, np.pi)
            else:
                aoa = true_aoa + rng.normal(0.0, sigma)
            aoa = float(np.pi - np.mod(np.pi - aoa, 2 * np.pi))
            local = T[:3, :3].T @ (ap.position - T[:3, 3])
            elevation = elevation_sigma = float("nan")
            if elevations:  # the radio's planar-array elevation, with its std model
                true_elevation = np.arctan2(local[2], np.hypot(local[0], local[1]))
                noise = rng.normal(0.0, estimator.elevation_sigma(sigma, true_elevation))
                elevation = float(np.clip(true_elevation + noise, 0.0, np.pi / 2))
                elevation_sigma = estimator.elevation_sigma(sigma, elevation)
            distance = np.linalg.norm(ap.position - T[:3, 3])
            rssi = round(-35.0 - 20.0 * np.log10(max(distance, 0.5)) + rng.normal(0.0, 2.0))
            bearings.append(
                BearingMeasurement(
                    stamp_ns=int(stamp_ns[i]),
                    txmac=ap.txmac,
                    aoa=aoa,
                    rssi=[rssi],
                    sigma=sigma,
                    confidence=0.9,
                    frame_id="wifi_radio",
                    elevation=elevation,
                    elevation_sigma=elevation_sigma,
                )
            )
            t += period_ns
    bearings.sort(key=lambda b: (b.stamp_ns, b.txmac))
    return World(truth, odom, bearings, aps, list(radio_pose))


def feed(graph, world: World, lag_ns: int = 300_000_000) -> list[OdometrySample]:
    """Feed a world to a graph as a live system would: each bearing ``lag_ns`` after its stamp.

    Returns the real-time estimates (one per odometry message).
    """
    out = []
    bearings = world.bearings
    k = 0
    for o in world.odom:
        while k < len(bearings) and bearings[k].stamp_ns + lag_ns <= o.stamp_ns:
            graph.add_bearing(bearings[k])
            k += 1
        corrected = graph.add_odometry(o)
        if corrected is not None:
            out.append(corrected)
    return out

"""The robot's true motion: waypoints driven in a loop, turning in place, with stops.

A differential-drive robot turns on the spot towards the next waypoint, drives straight to it
with a trapezoidal speed profile (the segment's cruise speed drawn from the scenario's range),
and sometimes stops for a while. The route repeats (reversed every other lap when
``alternate``) until the duration is reached, so places are revisited.
"""

from dataclasses import dataclass

import numpy as np

from wais_ros.core.geometry import wrap_angle
from wais_ros.tools.sim.scenario import RobotSpec


@dataclass
class DrivenPath:
    """The planar drive of ``base_link`` in ``map``, sampled at the odometry rate: the
    simulator's kinematic state (unwrapped yaw, speeds) that odometry and CSI are made from.

    Not a trajectory of stamped poses: the recording's ``/ground_truth`` is made from it, and
    evaluation reads that as a ``wais_ros.core.trajectory.PoseTrajectory``.
    """

    t: np.ndarray  # (T,) seconds from the start
    xy: np.ndarray  # (T, 2)
    yaw: np.ndarray  # (T,) unwrapped
    speed: np.ndarray  # (T,) forward speed, m/s
    yaw_rate: np.ndarray  # (T,) rad/s

    def distance(self) -> float:
        """Distance driven, metres."""
        return float(np.sum(np.linalg.norm(np.diff(self.xy, axis=0), axis=1)))

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(xy (F, 2), yaw (F,))`` interpolated linearly at times (s) within the run: the
        unwrapped yaw interpolates without a slerp."""
        xy = np.column_stack([np.interp(times, self.t, self.xy[:, i]) for i in range(2)])
        return xy, np.interp(times, self.t, self.yaw)


def trapezoid(length: float, vmax: float, amax: float) -> tuple[float, float, float]:
    """``(duration, peak speed, ramp time)`` of covering ``length`` from rest to rest."""
    ramp = vmax / amax
    if amax * ramp * ramp >= length:  # never reaches vmax: a triangle
        ramp = np.sqrt(length / amax)
        return 2.0 * ramp, amax * ramp, ramp
    return length / vmax + ramp, vmax, ramp


def _profile(
    tau: np.ndarray, length: float, vmax: float, amax: float
) -> tuple[np.ndarray, np.ndarray]:
    """Distance covered and speed at times ``tau`` into a trapezoidal move."""
    duration, peak, ramp = trapezoid(length, vmax, amax)
    tau = np.clip(tau, 0.0, duration)
    s = np.where(
        tau < ramp,
        0.5 * amax * tau**2,
        np.where(
            tau <= duration - ramp,
            0.5 * amax * ramp**2 + peak * (tau - ramp),
            length - 0.5 * amax * (duration - tau) ** 2,
        ),
    )
    v = np.where(
        tau < ramp, amax * tau, np.where(tau <= duration - ramp, peak, amax * (duration - tau))
    )
    return s, v


@dataclass
class _Move:
    """One piece of the plan: a turn in place, a straight drive or a stop."""

    kind: str
    xy0: np.ndarray
    xy1: np.ndarray
    yaw0: float
    yaw1: float
    vmax: float
    amax: float
    duration: float


def _plan(robot: RobotSpec, duration_s: float, rng: np.random.Generator) -> list[_Move]:
    route = [np.array(p) for p in robot.route]
    moves: list[_Move] = []
    xy = route[0]
    if len(route) == 1:  # a single waypoint: the robot stands there
        return [_Move("stop", xy, xy, 0.0, 0.0, 0.0, 1.0, duration_s)]
    yaw = float(np.arctan2(*(route[1] - route[0])[::-1]))
    elapsed, lap = 0.0, 0
    while elapsed < duration_s:
        # a closed loop from route[0]; every other lap the other way round when alternating
        points = route[::-1] if robot.alternate and lap % 2 else [*route[1:], route[0]]
        for target in points:
            delta = target - xy
            length = float(np.hypot(*delta))
            if length < 1e-6:
                continue
            heading = yaw + float(wrap_angle(np.arctan2(delta[1], delta[0]) - yaw))
            turn = abs(heading - yaw)
            if turn > 1e-6:
                t, _, _ = trapezoid(turn, robot.yaw_rate, robot.yaw_acceleration)
                moves.append(
                    _Move("turn", xy, xy, yaw, heading, robot.yaw_rate, robot.yaw_acceleration, t)
                )
                elapsed += t
            speed = float(rng.uniform(*robot.speed_range))
            t, _, _ = trapezoid(length, speed, robot.acceleration)
            moves.append(_Move("drive", xy, target, heading, heading, speed, robot.acceleration, t))
            elapsed += t
            xy, yaw = target, heading
            if rng.random() < robot.stop_probability:
                t = float(rng.uniform(*robot.stop_duration_s))
                moves.append(_Move("stop", xy, xy, yaw, yaw, 0.0, 1.0, t))
                elapsed += t
            if elapsed >= duration_s:
                break
        lap += 1
    return moves


def drive(
    robot: RobotSpec, duration_s: float, rate_hz: float, rng: np.random.Generator
) -> DrivenPath:
    """The true trajectory over ``duration_s`` sampled at ``rate_hz``."""
    moves = _plan(robot, duration_s, rng)
    ends = np.cumsum([m.duration for m in moves])
    t = np.arange(0.0, duration_s + 1e-9, 1.0 / rate_hz)
    which = np.minimum(np.searchsorted(ends, t, side="right"), len(moves) - 1)
    xy = np.zeros((len(t), 2))
    yaw = np.zeros(len(t))
    speed = np.zeros(len(t))
    yaw_rate = np.zeros(len(t))
    for i in np.unique(which):
        m = moves[i]
        sel = which == i
        tau = t[sel] - (ends[i] - m.duration)
        if m.kind == "drive":
            length = float(np.hypot(*(m.xy1 - m.xy0)))
            s, v = _profile(tau, length, m.vmax, m.amax)
            xy[sel] = m.xy0 + (s / length)[:, None] * (m.xy1 - m.xy0)
            yaw[sel] = m.yaw0
            speed[sel] = v
        elif m.kind == "turn":
            angle = abs(m.yaw1 - m.yaw0)
            s, v = _profile(tau, angle, m.vmax, m.amax)
            direction = np.sign(m.yaw1 - m.yaw0)
            xy[sel] = m.xy0
            yaw[sel] = m.yaw0 + direction * s
            yaw_rate[sel] = direction * v
        else:
            xy[sel] = m.xy0
            yaw[sel] = m.yaw0
    return DrivenPath(t=t, xy=xy, yaw=yaw, speed=speed, yaw_rate=yaw_rate)

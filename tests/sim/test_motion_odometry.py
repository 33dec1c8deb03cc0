"""The robot's motion and the odometry drift models against closed forms."""

from dataclasses import replace

import numpy as np
import pytest

from wais_ros.tools.sim.drift_models import DriftParameters, drift_parameters
from wais_ros.tools.sim.motion import DrivenPath, drive, trapezoid
from wais_ros.tools.sim.odometry import body_increments, drift, integrate
from wais_ros.tools.sim.scenario import load_scenario

ZERO = DriftParameters(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def straight_line(length=100.0, speed=0.5, rate=20.0) -> DrivenPath:
    t = np.arange(0.0, length / speed + 1e-9, 1.0 / rate)
    x = speed * t
    return DrivenPath(
        t,
        np.column_stack([x, np.zeros_like(x)]),
        np.zeros_like(t),
        np.full_like(t, speed),
        np.zeros_like(t),
    )


def test_trapezoid_closed_form():
    duration, peak, ramp = trapezoid(10.0, 1.0, 0.5)  # 2 s ramps covering 1 m each, 8 m cruise
    assert (duration, peak, ramp) == pytest.approx((12.0, 1.0, 2.0))
    duration, peak, ramp = trapezoid(1.0, 1.0, 0.5)  # never reaches 1 m/s: a triangle
    assert peak == pytest.approx(np.sqrt(0.5)) and duration == pytest.approx(2 * np.sqrt(2.0))


def test_office_drive_speeds_turns_stops_and_revisits():
    sc = load_scenario("office")
    truth = drive(sc.robot, 600.0, 20.0, np.random.default_rng(0))
    assert np.allclose(np.diff(truth.t), 0.05)
    step = np.linalg.norm(np.diff(truth.xy, axis=0), axis=1) / 0.05
    assert step.max() <= 1.0 + 1e-6 and truth.speed.max() > 0.8
    cruising = truth.speed[truth.speed > 0.05]
    assert np.median(cruising) > 0.3
    assert np.abs(truth.yaw_rate).max() <= 0.8 + 1e-6 and np.abs(truth.yaw_rate).max() > 0.7
    still = (step < 1e-9) & (np.abs(np.diff(truth.yaw)) < 1e-9)
    assert still.mean() > 0.01  # it stops sometimes
    # speeds reported match the motion (finite differences of the positions)
    np.testing.assert_allclose(step[1:-1], truth.speed[1:-2], atol=0.03)
    # every route waypoint is visited
    for p in sc.robot.route:
        assert np.min(np.linalg.norm(truth.xy - p, axis=1)) < 1e-6


def test_integrate_inverts_body_increments():
    truth = drive(load_scenario("small").robot, 40.0, 20.0, np.random.default_rng(1))
    xy, yaw = integrate(truth.xy[0], truth.yaw[0], *body_increments(truth))
    np.testing.assert_allclose(xy, truth.xy, atol=1e-9)
    np.testing.assert_allclose(yaw, truth.yaw, atol=1e-9)


def test_scale_error_grows_in_proportion_to_distance():
    truth = straight_line()
    odo = drift(truth, replace(ZERO, scale_sigma=0.02), np.random.default_rng(2))
    err = odo.xy[:, 0] - truth.xy[:, 0]
    ratio = err[20:] / truth.xy[20:, 0]
    assert np.ptp(ratio) < 1e-9 and abs(ratio[0]) > 1e-4  # one constant scale error
    np.testing.assert_allclose(odo.xy[:, 1], 0.0, atol=1e-12)


def test_yaw_bias_grows_heading_error_linearly_in_time():
    truth = straight_line()
    odo = drift(truth, replace(ZERO, yaw_bias_sigma=0.001), np.random.default_rng(3))
    heading_error = odo.yaw - truth.yaw
    slope = heading_error[-1] / truth.t[-1]
    np.testing.assert_allclose(heading_error, slope * truth.t, atol=1e-12)
    # lateral error of a constant turn rate b over a straight drive at v: v b t^2 / 2
    v, t = 0.5, truth.t[-1]
    assert odo.xy[-1, 1] == pytest.approx(v * slope * t**2 / 2, rel=0.01)


def test_translation_random_walk_grows_with_the_square_root_of_distance():
    truth = straight_line(length=50.0)
    sigma = 0.02
    finals = [
        drift(truth, replace(ZERO, translation_noise=sigma), np.random.default_rng(s)).xy[-1, 1]
        for s in range(300)
    ]
    assert np.std(finals) == pytest.approx(sigma * np.sqrt(50.0), rel=0.12)


def test_vio_jumps_happen_at_their_rate_and_covariance_grows():
    truth = straight_line(length=600.0, speed=1.0)
    p = replace(drift_parameters("vio"), jump_rate=0.05)
    odo = drift(truth, p, np.random.default_rng(4))
    assert len(odo.jumps) == pytest.approx(0.05 * 600.0, abs=4 * np.sqrt(30))
    assert np.all(np.diff(odo.variance[:, 0]) >= 0) and np.all(np.diff(odo.variance[:, 5]) >= 0)
    assert odo.variance[-1, 0] > 10 * odo.variance[0, 0]


def test_office_odometry_alone_drifts_a_few_metres():
    """The no-loop-closure baselines of the WAIS paper: a few metres median over 20 min."""
    sc = load_scenario("office")
    p = drift_parameters(sc.odometry.model, sc.odometry.overrides)
    medians = []
    for seed in range(6):
        streams = np.random.SeedSequence(seed).spawn(2)
        truth = drive(
            sc.robot, sc.duration_s, sc.odometry.rate_hz, np.random.default_rng(streams[0])
        )
        odo = drift(truth, p, np.random.default_rng(streams[1]))
        medians.append(np.median(np.linalg.norm(odo.xy - truth.xy, axis=1)))
    assert 1.0 < np.median(medians) < 8.0
    # and lio drifts less than vio, wheel more, on the same motion and seeds
    truth = drive(sc.robot, sc.duration_s, 20.0, np.random.default_rng(0))

    def ate(model):
        return np.median(
            [
                np.median(
                    np.linalg.norm(
                        drift(truth, drift_parameters(model), np.random.default_rng(s)).xy
                        - truth.xy,
                        axis=1,
                    )
                )
                for s in range(8)
            ]
        )

    assert ate("lio") < ate("vio") < ate("wheel")


def test_overrides_are_checked():
    with pytest.raises(ValueError, match="unknown drift parameter 'yaw_bias'"):
        drift_parameters("vio", {"yaw_bias": 0.1})
    with pytest.raises(ValueError, match="jump_rate must be a number >= 0"):
        drift_parameters("vio", {"jump_rate": -1})
    assert drift_parameters("vio", {"jump_rate": 0}).jump_rate == 0.0

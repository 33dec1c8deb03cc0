"""The channel against closed forms written here, independently of the simulator."""

import numpy as np
import pytest

from wais_ros.core.subcarriers import centre_frequency_hz, subcarrier_frequencies_hz
from wais_ros.tools.sim.channel import (
    channel_response,
    free_space_loss_1m_db,
    propagation_paths,
)
from wais_ros.tools.sim.floorplan import FloorPlan, mirror_points
from wais_ros.tools.sim.scenario import Material, Wall

C = 299_792_458.0
SQUARE = np.array([[0.0, 0.0], [0.0, 0.019], [-0.019, 0.0], [-0.019, 0.019]])


def plan_of(*walls, penetration=10.0, reflection=6.0) -> FloorPlan:
    mats = {"m": Material("m", penetration, reflection)}
    return FloorPlan.from_walls([Wall(a, b, "m") for a, b in walls], mats)


def empty_plan() -> FloorPlan:
    return FloorPlan.from_walls([], {})


def response_at(ap, rx_xy, antennas_xy, plan, channel=42, bw=80, z=0.0, order=1, n=2.0):
    rx = np.asarray(rx_xy, dtype=float)[None]
    paths = propagation_paths(np.asarray(ap, dtype=float), rx, plan, order)
    ant = np.column_stack([antennas_xy + rx, np.full(len(antennas_xy), z)])[None]
    freqs = subcarrier_frequencies_hz(channel, bw)
    H = channel_response(paths, ant, freqs, centre_frequency_hz(channel), 20.0, n)
    return paths, H[0]


def fit_bearing(H: np.ndarray, freqs: np.ndarray, positions: np.ndarray) -> float:
    """Steering-vector fit written from docs/FACTS.md s.3: a(theta) = exp(+j k (x cos + y sin))."""

    def power(theta: float) -> float:
        k = 2 * np.pi * freqs[:, None] / C
        a = np.exp(1j * k * (positions[:, 0] * np.cos(theta) + positions[:, 1] * np.sin(theta)))
        return float(np.sum(np.abs(np.sum(np.conj(a) * H, axis=1)) ** 2))

    grid = np.radians(np.arange(-180.0, 180.0, 0.5))
    best = grid[np.argmax([power(t) for t in grid])]
    fine = best + np.radians(np.linspace(-0.5, 0.5, 201))
    return float(fine[np.argmax([power(t) for t in fine])])


@pytest.mark.parametrize("bw", [80, 40, 20])
@pytest.mark.parametrize("bearing_deg", [-155.0, -90.0, -30.0, 0.0, 47.0, 120.0, 160.0])
def test_single_path_gives_back_its_bearing(bearing_deg, bw):
    theta = np.radians(bearing_deg)
    ap = [200.0 * np.cos(theta), 200.0 * np.sin(theta), 0.0]  # far field, same height
    _, H = response_at(ap, [0.0, 0.0], SQUARE, empty_plan(), bw=bw, order=0)
    est = fit_bearing(H, subcarrier_frequencies_hz(42, bw), SQUARE)
    err = np.degrees(np.angle(np.exp(1j * (est - theta))))
    assert abs(err) < 0.1


def test_mirror_points_closed_form():
    plan = plan_of(((0.0, 0.0), (10.0, 0.0)), ((2.0, 0.0), (2.0, 5.0)), ((0.0, 0.0), (4.0, 4.0)))
    images = mirror_points(np.array([3.0, 1.0]), plan)
    np.testing.assert_allclose(images[0], [3.0, -1.0], atol=1e-12)  # in y = 0
    np.testing.assert_allclose(images[1], [1.0, 1.0], atol=1e-12)  # in x = 2
    np.testing.assert_allclose(images[2], [1.0, 3.0], atol=1e-12)  # in y = x: swap


def test_image_source_reflection_delay_and_point():
    # a wall along y = 0; AP at (0, 2), receiver at (6, 1): the reflection point divides the
    # wall like the heights, x = 6 * 2 / (2 + 1) = 4, and the path is sqrt(6^2 + 3^2) long
    plan = plan_of(((-10.0, 0.0), (10.0, 0.0)))
    paths = propagation_paths(np.array([0.0, 2.0, 0.0]), np.array([[6.0, 1.0]]), plan, 1)
    assert len(paths.frame) == 2
    refl = np.flatnonzero(paths.reflections == 1)[0]
    np.testing.assert_allclose(paths.source[refl], [0.0, -2.0, 0.0])
    unfolded = np.hypot(4.0, 2.0) + np.hypot(2.0, 1.0)
    assert np.hypot(6.0, 3.0) == pytest.approx(unfolded)
    # the phase slope across subcarriers of the reflection alone is -2 pi d / c
    freqs = subcarrier_frequencies_hz(42, 80)
    only = propagation_paths(np.array([0.0, 2.0, 0.0]), np.array([[6.0, 1.0]]), plan, 1)
    keep = only.reflections == 1
    for name in ("frame", "source", "loss_db", "reflections", "wall"):
        setattr(only, name, getattr(only, name)[keep])
    ant = np.array([[[6.0, 1.0, 0.0]]])
    H = channel_response(only, ant, freqs, centre_frequency_hz(42), 20.0, 2.0)[0, :, 0]
    slope = np.polyfit(freqs, np.unwrap(np.angle(H)), 1)[0]
    assert -slope * C / (2 * np.pi) == pytest.approx(unfolded, abs=1e-6)
    # and its loss is the reflection loss plus distance, 6 dB below a direct path of equal length
    power_db = 10 * np.log10(np.mean(np.abs(H) ** 2))
    expected = 20.0 - free_space_loss_1m_db(centre_frequency_hz(42)) - 20 * np.log10(unfolded) - 6
    assert power_db == pytest.approx(expected, abs=1e-9)


def test_reflection_needs_to_hit_the_wall_segment():
    # the same geometry with a wall that ends before the reflection point (x = 4)
    plan = plan_of(((-10.0, 0.0), (3.0, 0.0)))
    paths = propagation_paths(np.array([0.0, 2.0, 0.0]), np.array([[6.0, 1.0]]), plan, 1)
    assert list(paths.reflections) == [0]


@pytest.mark.parametrize("exponent", [2.0, 3.0])
def test_path_loss_slope_and_reference(exponent):
    f = centre_frequency_hz(42)
    levels = []
    for d in (1.0, 10.0, 100.0):
        _, H = response_at([d, 0.0, 0.0], [0.0, 0.0], SQUARE[:1], empty_plan(), order=0, n=exponent)
        levels.append(10 * np.log10(np.mean(np.abs(H) ** 2)))
    assert levels[0] == pytest.approx(20.0 - 20 * np.log10(4 * np.pi * f / C), abs=1e-3)
    assert levels[0] - levels[1] == pytest.approx(10 * exponent, abs=1e-3)
    assert levels[1] - levels[2] == pytest.approx(10 * exponent, abs=1e-3)


def test_nlos_attenuation_is_the_penetration_loss():
    wall = ((5.0, -3.0), (5.0, 3.0))
    for loss in (3.0, 14.0):
        blocked, Hb = response_at(
            [10, 0, 0], [0, 0], SQUARE[:1], plan_of(wall, penetration=loss), order=0
        )
        clear, Hc = response_at([10, 0, 0], [0, 0], SQUARE[:1], empty_plan(), order=0)
        assert blocked.nlos.tolist() == [True] and clear.nlos.tolist() == [False]
        drop = 10 * np.log10(np.mean(np.abs(Hc) ** 2) / np.mean(np.abs(Hb) ** 2))
        assert drop == pytest.approx(loss, abs=1e-9)
    # a wall beside the line of sight blocks nothing
    beside, _ = response_at(
        [10, 0, 0], [0, 0], SQUARE[:1], plan_of(((5.0, 1.0), (5.0, 3.0))), order=0
    )
    assert beside.nlos.tolist() == [False]


def test_reflected_leg_through_another_wall_pays_its_loss():
    # mirror in y = 0, and a second wall crossing the leg from the AP down to the mirror wall
    plan = FloorPlan.from_walls(
        [Wall((-10.0, 0.0), (10.0, 0.0), "mirror"), Wall((-1.0, 1.0), (3.0, 1.0), "thin")],
        {"mirror": Material("mirror", 30.0, 4.0), "thin": Material("thin", 5.0, 9.0)},
    )
    paths = propagation_paths(np.array([0.0, 2.0, 0.0]), np.array([[6.0, 1.5]]), plan, 1)
    mirror = paths.loss_db[(paths.reflections == 1) & (paths.wall == 0)]
    assert mirror.tolist() == [pytest.approx(4.0 + 5.0)]


@pytest.mark.parametrize("bearing_deg", [-80.0, -35.0, 0.0, 20.0, 70.0])
def test_ula_gives_back_its_bearing_in_its_half_plane(bearing_deg):
    ula = np.array([[0.0, 0.0], [0.0, -0.026], [0.0, -0.052], [0.0, -0.078]])  # docs/FACTS.md s.3
    theta = np.radians(bearing_deg)
    ap = [200.0 * np.cos(theta), 200.0 * np.sin(theta), 0.0]
    _, H = response_at(ap, [0.0, 0.0], ula, empty_plan(), order=0)
    est = fit_bearing(H, subcarrier_frequencies_hz(42, 80), ula)
    mirrored = np.pi - est  # a ULA along y cannot tell theta from pi - theta
    err = min(abs(np.angle(np.exp(1j * (e - theta)))) for e in (est, mirrored))
    assert np.degrees(err) < 0.1


def test_second_order_images_between_two_parallel_walls():
    # walls y = 0 and y = 4; AP (0, 1), receiver (6, 1). Off y=0 then y=4: the image is
    # (0, -1) then (0, 9); off y=4 then y=0: (0, 7) then (0, -7). Both unfold to 10 m.
    plan = plan_of(((-20.0, 0.0), (20.0, 0.0)), ((-20.0, 4.0), (20.0, 4.0)), reflection=6.0)
    paths = propagation_paths(np.array([0.0, 1.0, 0.0]), np.array([[6.0, 1.0]]), plan, 2)
    double = paths.reflections == 2
    got = sorted(map(tuple, paths.source[double][:, :2].round(9)))
    assert got == [(0.0, -7.0), (0.0, 9.0)]
    assert np.hypot(6.0, 8.0) == pytest.approx(10.0)
    np.testing.assert_allclose(paths.loss_db[double], 12.0)
    assert sorted(paths.reflections.tolist()) == [0, 1, 1, 2, 2]
    # first order only leaves the double bounces out
    assert sorted(
        propagation_paths(
            np.array([0.0, 1.0, 0.0]), np.array([[6.0, 1.0]]), plan, 1
        ).reflections.tolist()
    ) == [0, 1, 1]

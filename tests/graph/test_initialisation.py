"""AP starts: triangulated from the first bearings, robust to outliers, and honest when unsure."""

import numpy as np

from wifi_graph_node.initialisation import (
    Rays,
    Triangulation,
    angular_spread,
    explains,
    fuse_with_map,
    strongest_rssi_start,
    triangulate,
)

AP = np.array([6.0, 4.0])


def _rays(origins, sigma_deg=0.0, outliers=0.0, seed=0):
    rng = np.random.default_rng(seed)
    origins = np.asarray(origins, dtype=float)
    angles = np.arctan2(AP[1] - origins[:, 1], AP[0] - origins[:, 0])
    angles = angles + rng.normal(0.0, np.radians(sigma_deg), len(angles)) if sigma_deg else angles
    bad = rng.random(len(angles)) < outliers
    angles[bad] = rng.uniform(-np.pi, np.pi, bad.sum())
    sigma = np.radians(max(sigma_deg, 1.0))
    return Rays(origins, angles, np.full(len(angles), sigma))


def _line(n, start=(0.0, 0.0), end=(12.0, 0.0)):
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(start) + t * (np.asarray(end) - np.asarray(start))


def test_exact_rays_give_the_ap():
    found = triangulate(_rays(_line(20)), 8, 0.5, 0.35, 1.5)
    assert found is not None and np.linalg.norm(found.position - AP) < 0.01


def test_noise_and_20_percent_outliers():
    errors = []
    for seed in range(5):
        found = triangulate(_rays(_line(40), 5.0, 0.2, seed), 8, 0.5, 0.35, 1.5)
        assert found is not None
        errors.append(np.linalg.norm(found.position - AP))
    assert np.median(errors) < 0.5


def test_rays_that_do_not_cross_give_no_start():
    # driving straight at the AP: every ray is the same line
    toward = _line(20, (-10.0, 4.0), (0.0, 4.0))
    assert triangulate(_rays(toward), 8, 0.5, 0.35, 1.5) is None
    # a short baseline far away: a pencil of rays, no reliable crossing
    far = _line(20, (0.0, -40.0), (1.0, -40.0))
    assert triangulate(_rays(far, 5.0), 8, 0.5, 0.35, 1.5) is None


def test_spread_and_rssi_start():
    assert np.isclose(angular_spread(np.array([[1.0, 0.0], [0.0, 1.0]]), np.zeros(2)), np.pi / 2)
    origins = np.array([[0.0, 0.0], [5.0, 3.0], [9.0, 0.0]])
    start = strongest_rssi_start(
        origins, np.array([0.0, np.pi / 2, 0.0]), np.array([-60, -40, -55])
    )
    assert np.allclose(start, [5.0, 3.1])
    assert strongest_rssi_start(origins, np.zeros(3), np.array([])) is None


def test_a_map_position_is_explained_only_by_rays_that_pin_it():
    rays = _rays(_line(40), 5.0, 0.2, seed=1)
    assert explains(rays, AP, 8, 0.35, 1.5)
    assert not explains(rays, AP + np.array([3.0, 0.0]), 8, 0.35, 1.5)
    # a pencil of rays from afar fits a point 3 m further along it as well: it tells nothing
    far = _rays(_line(20, (0.0, -40.0), (1.0, -40.0)), 1.0)
    behind = AP + 3.0 * (AP - far.origins.mean(axis=0)) / np.linalg.norm(AP - far.origins[0])
    assert not explains(far, AP, 8, 0.35, 1.5) and not explains(far, behind, 8, 0.35, 1.5)


def test_a_map_and_a_triangulation_fuse_or_disagree():
    found = Triangulation(AP, np.eye(2) * 0.25, np.arange(10))
    # a map 2 m off with std 1 m, rays good to 0.5 m: they agree, and the fused position is
    # 4/5 of the way to the rays' (information 4 against 1)
    fused = fuse_with_map(found, AP + np.array([2.0, 0.0]), np.eye(2))
    assert fused is not None and np.allclose(fused, AP + np.array([0.4, 0.0]))
    # the same map said to be good to 0.1 m: the two cannot both be right
    assert fuse_with_map(found, AP + np.array([2.0, 0.0]), np.eye(2) * 0.01) is None

"""Algorithm 1 (UD heatmap) against a literal loop version, hand cases, downsampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sb3_mun.config import MUNConfig
from sb3_mun.core import heatmap as hm
from sb3_mun.core.heatmap import density_map, downsample, downsample_weights, ud_heatmap, user_counts


def literal_algorithm1(users, side, n, coh_r, broad_r, iterations):
    """The paper's Algorithm 1, literally: per-pixel loops, Jacobi passes."""
    h = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            x = i * side / (n - 1)
            y = j * side / (n - 1)
            h[i, j] = sum(1 for ux, uy in users if (x - ux) ** 2 + (y - uy) ** 2 <= coh_r ** 2)
    for _ in range(iterations):
        new = np.empty_like(h)
        for i in range(n):
            for j in range(n):
                total, count = 0.0, 0
                for a in range(max(0, i - broad_r), min(n - 1, i + broad_r) + 1):
                    for b in range(max(0, j - broad_r), min(n - 1, j + broad_r) + 1):
                        total += h[a, b]
                        count += 1
                new[i, j] = total / count
        h = new
    return h


def test_hand_computed_tiny_case():
    # n=3 over 100 m: pixels at 0, 50, 100. One user at the centre, cohesion radius 50
    # (inclusive): the centre and its four edge neighbours count it, the corners (70.7 m) do not.
    users = np.array([[50.0, 50.0]])
    h0 = ud_heatmap(users, 100.0, 3, 50.0, 1, 0)
    assert h0.tolist() == [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    # one pass of the clipped 3x3 mean: corner 3/4, edge 4/6, centre 5/9
    h1 = ud_heatmap(users, 100.0, 3, 50.0, 1, 1)
    expected = np.array([[3 / 4, 4 / 6, 3 / 4], [4 / 6, 5 / 9, 4 / 6], [3 / 4, 4 / 6, 3 / 4]])
    assert np.allclose(h1, expected, rtol=0, atol=1e-12)
    # a second pass from h1 (Jacobi), corner: mean of h1[0:2, 0:2]
    h2 = ud_heatmap(users, 100.0, 3, 50.0, 1, 2)
    assert h2[0, 0] == pytest.approx((3 / 4 + 2 * 4 / 6 + 5 / 9) / 4, abs=1e-12)
    assert h2[1, 1] == pytest.approx(expected.mean(), abs=1e-12)


def test_index_convention_is_x_y():
    # a user at x = side, y = 0 lights pixel [n-1, 0], not [0, n-1]
    h = ud_heatmap(np.array([[1000.0, 0.0]]), 1000.0, 11, 10.0, 0, 0)
    assert h[10, 0] == 1.0
    assert h.sum() == 1.0
    h = ud_heatmap(np.array([[300.0, 700.0]]), 1000.0, 11, 10.0, 0, 0)
    assert h[3, 7] == 1.0 and h.sum() == 1.0


def test_cohesion_inclusive_on_exact_distances():
    # pixels every 10 m; user on pixel (5, 5); radius 20 m reaches (7, 5) exactly: the
    # (dx, dy) pixel offsets with dx^2 + dy^2 <= 4 are 13
    users = np.array([[50.0, 50.0]])
    h = ud_heatmap(users, 100.0, 11, 20.0, 0, 0)
    assert h[7, 5] == 1 and h[5, 7] == 1 and h[3, 5] == 1 and h[5, 3] == 1
    expected = literal_algorithm1([(50.0, 50.0)], 100.0, 11, 20.0, 0, 0)
    assert np.array_equal(h, expected)
    assert h.sum() == 13  # (dx, dy) in pixels with dx^2 + dy^2 <= 4
    assert h[8, 5] == 0 and h[7, 7] == 0


def test_coh_r_zero_counts_exact_positions_only():
    users = np.array([[20.0, 40.0], [20.0, 40.0], [25.0, 40.0]])
    h = ud_heatmap(users, 100.0, 11, 0.0, 0, 0)
    assert h[2, 4] == 2 and h.sum() == 2


@st.composite
def heatmap_cases(draw):
    n = draw(st.integers(2, 13))
    side = draw(st.sampled_from([100.0, 250.0, 1000.0]))
    step = side / (n - 1)
    on_grid = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)).map(
        lambda t: (t[0] * side / (n - 1), t[1] * side / (n - 1)))
    anywhere = st.tuples(st.floats(0, side), st.floats(0, side))
    users = draw(st.lists(st.one_of(on_grid, anywhere), min_size=0, max_size=15))
    coh_r = draw(st.one_of(st.just(0.0), st.integers(0, 4).map(lambda k: k * step),
                           st.floats(0, side / 2)))
    broad_r = draw(st.integers(0, n + 1))
    iterations = draw(st.integers(0, 3))
    return users, side, n, coh_r, broad_r, iterations


@given(heatmap_cases())
def test_matches_literal_algorithm1(case):
    users, side, n, coh_r, broad_r, iterations = case
    arr = np.array(users, dtype=float).reshape(-1, 2)
    got = ud_heatmap(arr, side, n, coh_r, broad_r, iterations)
    expected = literal_algorithm1(users, side, n, coh_r, broad_r, iterations)
    assert got.shape == (n, n)
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-9)
    if iterations == 0:
        assert np.array_equal(got, expected)  # integer counts, exactly


def test_matches_literal_on_random_setting_sizes():
    g = np.random.default_rng(0)
    users = g.uniform(0, 1000, (40, 2))
    for broad_r, iterations in [(0, 0), (0, 3), (2, 0), (2, 3), (5, 1)]:
        got = ud_heatmap(users, 1000.0, 21, 100.0, broad_r, iterations)
        expected = literal_algorithm1(users.tolist(), 1000.0, 21, 100.0, broad_r, iterations)
        assert np.allclose(got, expected, rtol=1e-10, atol=1e-10)


def test_broad_r_zero_is_identity():
    g = np.random.default_rng(1)
    users = g.uniform(0, 1000, (30, 2))
    h0 = ud_heatmap(users, 1000.0, 31, 80.0, 0, 0)
    assert np.array_equal(ud_heatmap(users, 1000.0, 31, 80.0, 0, 5), h0)


def test_mass_preserved_away_from_border_and_smoothing_properties():
    # a single user in the middle: the support stays inside, so the box mean preserves mass
    users = np.array([[500.0, 500.0]])
    h0 = ud_heatmap(users, 1000.0, 41, 50.0, 2, 0)
    prev = h0
    for k in (1, 2, 3):
        hk = ud_heatmap(users, 1000.0, 41, 50.0, 2, k)
        assert hk.sum() == pytest.approx(h0.sum(), rel=1e-12)
        assert hk.max() <= prev.max() + 1e-12  # a mean never exceeds the previous maximum
        assert hk.min() >= 0.0
        assert np.count_nonzero(hk) > np.count_nonzero(prev)  # it spreads
        prev = hk
    # symmetric under x <-> y and the flips (the user is at the centre)
    assert np.allclose(prev, prev.T) and np.allclose(prev, prev[::-1]) and np.allclose(prev, prev[:, ::-1])


def test_full_window_gives_global_mean():
    g = np.random.default_rng(2)
    users = g.uniform(0, 100, (10, 2))
    h0 = ud_heatmap(users, 100.0, 9, 30.0, 0, 0)
    h = ud_heatmap(users, 100.0, 9, 30.0, 8, 1)  # every window is the whole map
    assert np.allclose(h, h0.mean())


def test_no_users_gives_zero_map():
    h = ud_heatmap(np.zeros((0, 2)), 1000.0, 11, 100.0, 1, 2)
    assert h.shape == (11, 11) and not h.any()


@pytest.mark.parametrize("kwargs", [
    dict(side_m=0.0), dict(side_m=-5.0), dict(n=1), dict(n=2.5), dict(coh_r_m=-1.0),
    dict(broad_r=-1), dict(broad_r=1.5), dict(iterations=-1), dict(iterations=0.5),
])
def test_bad_args_raise(kwargs):
    args = dict(users_xy=np.array([[1.0, 1.0]]), side_m=100.0, n=11, coh_r_m=10.0, broad_r=1,
                iterations=1)
    args.update(kwargs)
    with pytest.raises(ValueError):
        ud_heatmap(**args)


# ----------------------------------------------------------------------------- downsampling
@pytest.mark.parametrize("n, cells", [(11, 10), (21, 10), (101, 10), (31, 10), (13, 4), (5, 4)])
def test_downsample_weights(n, cells):
    w = downsample_weights(n, cells)
    assert w.shape == (cells + 1, n)
    assert np.allclose(w.sum(axis=1), 1.0)
    assert np.all(w >= 0)
    s = (n - 1) // cells
    for k in range(cells + 1):
        # intersection k sits on pixel k*s and pools from there
        assert w[k, k * s] == w[k].max() > 0
        # only pixels within half a cell
        far = np.abs(np.arange(n) - k * s) * 2 > s
        assert not w[k, far].any()


def test_downsample_weights_documented_rule_n101():
    w = downsample_weights(101, 10)
    # border intersection 0: pixels 0..4 (weight 1) and pixel 5 (half): 5.5 in all
    row0 = np.zeros(101)
    row0[:5] = 1.0
    row0[5] = 0.5
    assert np.allclose(w[0], row0 / 5.5)
    # interior intersection 5 (pixel 50): pixels 46..54 and half of 45 and 55: 10 in all
    row5 = np.zeros(101)
    row5[46:55] = 1.0
    row5[45] = row5[55] = 0.5
    assert np.allclose(w[5], row5 / 10.0)
    # every pixel's weights (before normalisation) add to 1: nothing lost, nothing doubled
    raw = w * np.array([5.5] + [10.0] * 9 + [5.5])[:, None]
    assert np.allclose(raw.sum(axis=0), 1.0)


def test_downsample_weights_identity_when_same_size():
    assert np.array_equal(downsample_weights(11, 10), np.eye(11))


def test_downsample_constant_and_linear():
    assert np.allclose(downsample(np.full((101, 101), 3.5), 10), 3.5)
    assert downsample(np.full((101, 101), 3.5), 10).shape == (11, 11)
    # an [x, y] map that depends on x only stays so (index convention survives pooling)
    ramp = np.repeat(np.arange(21.0)[:, None], 21, axis=1)
    d = downsample(ramp, 10)
    assert np.allclose(d, d[:, :1])
    assert np.all(np.diff(d[:, 0]) > 0)
    # interior intersections of a symmetric window recover the ramp value exactly
    assert np.allclose(d[1:-1, 0], 2.0 * np.arange(1, 10))


def test_downsample_bad_shapes():
    with pytest.raises(ValueError):
        downsample(np.zeros((101, 100)), 10)
    with pytest.raises(ValueError):
        downsample(np.zeros(101), 10)
    with pytest.raises(ValueError):
        downsample(np.zeros((100, 100)), 10)  # 99 not a multiple of 10
    with pytest.raises(ValueError):
        downsample_weights(100, 10)


# ----------------------------------------------------------------------------- env maps
def test_density_map_sums_to_users(preset_cfg):
    g = np.random.default_rng(4)
    users = g.uniform(0, preset_cfg.side_m, (preset_cfg.n_users, 2))
    d = density_map(users, preset_cfg)
    assert d.shape == (preset_cfg.grid_m, preset_cfg.grid_m)
    assert d.sum() == pytest.approx(preset_cfg.n_users, rel=1e-12)
    assert d.min() >= 0


def test_density_map_is_scaled_downsampled_heatmap():
    cfg = MUNConfig()
    g = np.random.default_rng(5)
    users = g.uniform(0, 1000, (37, 2))
    h = ud_heatmap(users, cfg.side_m, cfg.heatmap_n, cfg.coh_r_m, cfg.broad_r, cfg.heatmap_iters)
    w = downsample_weights(cfg.heatmap_n, cfg.grid_cells)
    h2 = w @ h @ w.T
    assert np.allclose(density_map(users, cfg), h2 * 37 / h2.sum())


def test_density_map_peaks_at_hotspot():
    cfg = MUNConfig()
    users = np.tile([[300.0, 700.0]], (50, 1))
    d = density_map(users, cfg)
    assert np.unravel_index(np.argmax(d), d.shape) == (3, 7)


def test_user_counts():
    cfg = MUNConfig()
    users = np.array([[0.0, 0.0], [49.0, 0.0], [51.0, 0.0], [1000.0, 1000.0], [320.0, 680.0],
                      [290.0, 710.0]])
    c = user_counts(users, cfg)
    assert c.shape == (11, 11)
    assert c.sum() == 6
    assert c[0, 0] == 2 and c[1, 0] == 1 and c[10, 10] == 1 and c[3, 7] == 2


def test_user_counts_sum_random(preset_cfg):
    g = np.random.default_rng(6)
    users = g.uniform(0, preset_cfg.side_m, (preset_cfg.n_users, 2))
    assert user_counts(users, preset_cfg).sum() == preset_cfg.n_users


def test_pixel_coordinates():
    assert np.allclose(hm.pixel_coordinates(1000.0, 101), np.arange(101) * 10.0)


# ----------------------------------------------------------------------------- per-move kernels
@given(heatmap_cases())
def test_per_move_heatmap_matches_literal_algorithm1(case):
    users, side, n, coh_r, broad_r, iterations = case
    arr = np.array(users, dtype=float).reshape(-1, 2)
    got = hm.ud_heatmap_per_move(arr, side, n, coh_r, broad_r, iterations)
    expected = literal_algorithm1(users, side, n, coh_r, broad_r, iterations)
    assert got.shape == (n, n)
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-9)
    if iterations == 0:
        assert np.array_equal(got, expected)  # the same pixels count each user


@given(st.integers(4, 12), st.integers(2, 4), st.integers(0, 120), st.integers(0, 2**31 - 1),
       st.sampled_from([0, 1, 3]), st.sampled_from([0, 2, 5]))
def test_per_move_density_equals_density_map(grid_cells, px_per_cell, n_users, seed, iterations, broad_r):
    cfg = MUNConfig(grid_cells=grid_cells, heatmap_n=px_per_cell * grid_cells + 1, heatmap_iters=iterations,
                    broad_r=broad_r)
    g = np.random.default_rng(seed)
    users = g.uniform(0, cfg.side_m, (n_users, 2))
    users[: n_users // 4] = np.rint(users[: n_users // 4] / 50.0) * 50.0  # on pixels and borders
    expected = density_map(users, cfg)
    got = hm.density_map_per_move(users, cfg)
    assert got.shape == expected.shape == (cfg.grid_m, cfg.grid_m)
    assert np.allclose(got, expected, rtol=1e-10, atol=1e-10 * max(1.0, expected.max()))
    assert got.min() >= 0.0
    assert got.sum() == pytest.approx(n_users if expected.sum() > 0 else 0.0, rel=1e-9, abs=1e-9)


def test_per_move_density_on_a_5km_area():
    cfg = MUNConfig(grid_cells=50)
    users = np.random.default_rng(3).uniform(0, cfg.side_m, (2500, 2))
    assert np.allclose(hm.density_map_per_move(users, cfg), density_map(users, cfg), rtol=1e-10, atol=1e-12)


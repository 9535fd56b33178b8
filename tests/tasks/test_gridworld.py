from __future__ import annotations

import numpy as np
import pytest

from wayex.tasks.gridworld import bellman_values, make_gridworld, run_gridworld, shortest_path, wayex_values


@pytest.mark.parametrize("size, seed, gamma", [(5, 0, 0.9), (7, 1, 0.99), (9, 2, 0.8), (6, 3, 0.5)])
def test_wayex_values_equal_bellman_values_on_an_optimal_path(size, seed, gamma):
    world = make_gridworld(size, seed)
    path = shortest_path(world)
    bellman = bellman_values(world, gamma)
    wayex = wayex_values(world, path, gamma)
    on_path_bellman = np.array([bellman[p] for p in path])
    on_path_wayex = np.array([wayex[p] for p in path])
    np.testing.assert_allclose(on_path_wayex, on_path_bellman, atol=1e-8)
    assert on_path_wayex[-1] == 0.0


def test_off_path_cells_get_the_far_value_which_is_a_lower_bound():
    world = make_gridworld(7, 0)
    path = shortest_path(world)
    bellman, wayex = bellman_values(world, 0.9), wayex_values(world, path, 0.9)
    free = ~np.isnan(bellman)
    assert np.all(wayex[free] <= bellman[free] + 1e-9)


def test_run_gridworld_prints_three_grids_and_saves_a_png(tmp_path):
    out = tmp_path / "grid.png"
    text = run_gridworld(size=5, seed=0, out=out)
    assert "(a)" in text and "(b)" in text and "(c)" in text and "WayEx == Bellman: True" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_size_is_validated():
    with pytest.raises(ValueError, match="size"):
        make_gridworld(2)


def test_the_value_panels_share_one_colour_scale(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from unittest import mock

    import matplotlib.pyplot as plt

    world = make_gridworld(5, 0)
    bellman, wayex = bellman_values(world, 0.9), wayex_values(world, shortest_path(world), 0.9)
    assert np.nanmin(wayex) < np.nanmin(bellman)  # the far value: one scale per panel would differ
    with mock.patch.object(plt, "close"):  # keep the figure open to read its colour scales
        run_gridworld(size=5, seed=0, out=tmp_path / "grid.png", gamma=0.9)
        figure = plt.gcf()
    reward, bellman_panel, wayex_panel = (ax.images[0].norm for ax in figure.axes[:3])
    plt.close(figure)
    assert (bellman_panel.vmin, bellman_panel.vmax) == (wayex_panel.vmin, wayex_panel.vmax)
    assert bellman_panel.vmin == pytest.approx(np.nanmin(wayex)) and bellman_panel.vmax == 0.0
    assert (reward.vmin, reward.vmax) == (-1.0, 0.0)  # the reward is not a value: its own scale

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

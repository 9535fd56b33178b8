"""The grid-world toy of Fig. 2: Bellman values of a sparse reward vs WayEx values from one path.

Moves are up/down/left/right; walls block. The reward follows wayex's convention for every task:
a move pays 0 if it reaches the goal (which ends the episode) and -1 otherwise.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wayex.reward import WaypointRewardConfig, WaypointRewarder

MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))


@dataclass(frozen=True)
class GridWorld:
    """A square grid with walls, a start (bottom-left) and a goal (top-right)."""

    walls: np.ndarray
    """bool (size, size): True where a wall is."""
    start: tuple[int, int]
    goal: tuple[int, int]

    @property
    def size(self) -> int:
        return int(self.walls.shape[0])

    def neighbours(self, cell: tuple[int, int]) -> list[tuple[int, int]]:
        """Cells one move away (a move into a wall or off the grid stays put)."""
        out = []
        for dr, dc in MOVES:
            r, c = cell[0] + dr, cell[1] + dc
            out.append((r, c) if 0 <= r < self.size and 0 <= c < self.size and not self.walls[r, c] else cell)
        return out


def make_gridworld(size: int = 7, seed: int = 0, wall_fraction: float = 0.2) -> GridWorld:
    """A random grid whose goal is reachable from its start.

    :param size: side length (>= 3).
    :param seed: seeds the wall layout.
    :param wall_fraction: share of cells that are walls (start and goal never are).
    """
    if size < 3:
        raise ValueError(f"--size must be >= 3, got {size}")
    rng = np.random.default_rng(seed)
    start, goal = (size - 1, 0), (0, size - 1)
    for _ in range(1000):
        walls = rng.random((size, size)) < wall_fraction
        walls[start] = walls[goal] = False
        world = GridWorld(walls=walls, start=start, goal=goal)
        if shortest_path(world) is not None:
            return world
    raise RuntimeError("no solvable grid found")  # pragma: no cover - 1000 tries at 20 % walls


def shortest_path(world: GridWorld) -> list[tuple[int, int]] | None:
    """A shortest start-to-goal path (breadth-first), as the demonstration; None if unreachable."""
    parent: dict[tuple[int, int], tuple[int, int] | None] = {world.start: None}
    queue = deque([world.start])
    while queue:
        cell = queue.popleft()
        if cell == world.goal:
            path = [cell]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])  # type: ignore[arg-type]
            return path[::-1]
        for nxt in world.neighbours(cell):
            if nxt not in parent:
                parent[nxt] = cell
                queue.append(nxt)
    return None


def bellman_values(world: GridWorld, gamma: float, tol: float = 1e-10) -> np.ndarray:
    """Value iteration on the sparse reward; walls are NaN, unreachable cells stay at -1/(1-gamma)."""
    values = np.zeros(world.walls.shape)
    while True:
        new = np.full(world.walls.shape, np.nan)
        for r in range(world.size):
            for c in range(world.size):
                if world.walls[r, c]:
                    continue
                if (r, c) == world.goal:
                    new[r, c] = 0.0
                    continue
                best = -np.inf
                for nxt in world.neighbours((r, c)):
                    q = 0.0 if nxt == world.goal else -1.0 + gamma * values[nxt]
                    best = max(best, q)
                new[r, c] = best
        done = np.nanmax(np.abs(np.nan_to_num(new) - np.nan_to_num(values))) < tol
        values = new
        if done:
            return values


def wayex_values(world: GridWorld, path: list[tuple[int, int]], gamma: float) -> np.ndarray:
    """Eq. 3 for every free cell, from the demonstration ``path``, using the real rewarder.

    Waypoints are the path's (row, col) coordinates; a cell is proximal only to a waypoint it sits
    on (threshold 0.5 of a cell), so off-path cells get the far value. Walls are NaN.
    """
    config = WaypointRewardConfig(
        gamma=gamma, max_episode_steps=world.size * world.size, initial_threshold=0.49, threshold_step_multiplier=0.0
    )
    rewarder = WaypointRewarder(demo_features=np.array(path, dtype=float), config=config)
    cells = np.array([(r, c) for r in range(world.size) for c in range(world.size)], dtype=float)
    scores = rewarder.score(cells)
    values = np.array([s.value for s in scores]).reshape(world.walls.shape)
    values[world.walls] = np.nan
    return values + 0.0  # no -0.0 in the printout


def format_grid(values: np.ndarray, fmt: str = "{:7.2f}") -> str:
    """A grid of numbers as text; NaN (walls) as ``#``."""
    rows = []
    for row in values:
        rows.append(" ".join("      #" if np.isnan(v) else fmt.format(v) for v in row))
    return "\n".join(rows)


def run_gridworld(*, size: int = 7, seed: int = 0, out: str | Path | None = "gridworld.png", gamma: float = 0.9) -> str:
    """Build a grid, solve it, compute WayEx values from one shortest path; print and plot all three.

    :param size: side length.
    :param seed: wall layout seed.
    :param out: PNG path (None: no figure).
    :param gamma: discount.
    :return: the three grids as text.
    """
    world = make_gridworld(size, seed)
    path = shortest_path(world)
    assert path is not None
    reward = np.where(world.walls, np.nan, -1.0)
    reward[world.goal] = 0.0
    bellman = bellman_values(world, gamma)
    wayex = wayex_values(world, path, gamma)
    on_path = np.array([bellman[p] for p in path]), np.array([wayex[p] for p in path])
    matches = bool(np.allclose(*on_path))
    text = "\n\n".join(
        [
            f"(a) sparse reward (0 at the goal, -1 elsewhere; # = wall), start {world.start}, goal {world.goal}\n" + format_grid(reward),
            f"(b) Bellman values, gamma = {gamma}\n" + format_grid(bellman),
            f"(c) WayEx values from one demonstration ({len(path)} states; off-path cells get the far value)\n" + format_grid(wayex),
            f"on the demonstration path WayEx == Bellman: {matches}",
        ]
    )
    if out is not None:
        _plot(world, path, (reward, bellman, wayex), Path(out))
    return text


def value_scale(bellman: np.ndarray, wayex: np.ndarray) -> tuple[float, float]:
    """The colour range of the value panels, one for both so that a colour is one value in each.

    WayEx's off-path cells get the far value, below every Bellman value: a scale per panel would
    paint a Bellman value and a lower WayEx value the same colour.

    :param bellman: the Bellman values (NaN: walls).
    :param wayex: the WayEx values (NaN: walls).
    :return: (lowest, highest) value over both.
    """
    return float(min(np.nanmin(bellman), np.nanmin(wayex))), float(max(np.nanmax(bellman), np.nanmax(wayex)))


def _plot(world: GridWorld, path: list[tuple[int, int]], grids: tuple[np.ndarray, ...], out: Path) -> None:
    """The three panels as a PNG: the reward on its own scale, the two value grids on one.

    :param world: the grid.
    :param path: the demonstration.
    :param grids: reward, Bellman values, WayEx values.
    :param out: the PNG to write (atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    from wayex.io import atomic_path

    titles = ("(a) sparse reward", "(b) Bellman values", "(c) WayEx, one demonstration")
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    values = Normalize(*value_scale(grids[1], grids[2]))
    norms = (Normalize(-1.0, 0.0), values, values)
    images = []
    for ax, grid, title, norm in zip(axes, grids, titles, norms, strict=True):
        image = ax.imshow(grid, cmap="viridis", norm=norm)
        images.append(image)
        middle = (norm.vmin + norm.vmax) / 2
        for (r, c), v in np.ndenumerate(grid):
            ax.text(c, r, "#" if np.isnan(v) else f"{v:.1f}", ha="center", va="center", fontsize=7,
                    color="white" if not np.isnan(v) and v < middle else "black")
        ax.plot([p[1] for p in path], [p[0] for p in path], color="red", linewidth=1.0, alpha=0.6)
        ax.set_title(title)
        ax.set_xticks([])
        ax.set_yticks([])
    # a colour bar beside each panel keeps the three the same size; (b)'s and (c)'s are the same bar
    for ax, image, label in zip(axes, images, ("reward", "value (scale of b and c)", "value (scale of b and c)")):
        fig.colorbar(image, ax=ax, fraction=0.046, label=label)
    fig.tight_layout()
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)

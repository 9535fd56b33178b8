"""Where along the demonstration a policy can finish the task: success from the demo's own states.

``wayex eval RUN --demo-states`` restores the simulator at every ``stride``-th state of the run's
demonstration (as ``--demo-starts`` does in training), lets the policy act from there for a whole
episode, and saves the success rate and the highest waypoint reached per start state as CSV and
as a plot with the run's last demo-start curriculum position marked. It shows where a reverse
curriculum stalls and whether a policy still finishes from the states it was trained from
before: a profile that is high near the goal and falls to 0 before the curriculum's start says
that the agent cannot yet do the part of the demo just before it.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wayex.demo import Demonstration
from wayex.io import atomic_path, write_text_atomic
from wayex.reward import WaypointRewarder
from wayex.tasks.base import TaskEnv
from wayex.training.evaluation import Episode, highest_entered_waypoint, play_episode


@dataclass(frozen=True)
class DemoStateProfile:
    """Success of episodes started from demo states.

    :param states: the demo state indices episodes started from, ascending (S,).
    :param success: success rate from each of them (S,).
    :param mean_best_waypoint: mean over the episodes of the highest waypoint whose box a state
        after the restored one was in (S,); -1 where no box was entered (or without a rewarder).
    :param episodes: episodes per start state.
    :param num_states: the demonstration's T + 1.
    :param curriculum_start: the run's last demo-start curriculum position (None: unknown).
    """

    states: np.ndarray
    success: np.ndarray
    mean_best_waypoint: np.ndarray
    episodes: int
    num_states: int
    curriculum_start: int | None = None

    @property
    def mean_success(self) -> float:
        """The success rate over every start state."""
        return float(np.mean(self.success)) if self.success.size else math.nan

    @property
    def earliest_solved(self) -> int | None:
        """The earliest start state from which the policy is at 1.0 and stays at 1.0 from every
        later start: below it the profile has its first hole (None: not even the last start)."""
        solved = None
        for state, rate in zip(self.states[::-1], self.success[::-1]):
            if rate < 1.0:
                break
            solved = int(state)
        return solved

    def to_csv(self) -> str:
        """One row per start state: its index, the success rate, the mean highest waypoint, episodes."""
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(["demo_state", "success_rate", "mean_best_waypoint", "episodes"])
        for state, rate, reached in zip(self.states, self.success, self.mean_best_waypoint):
            writer.writerow([int(state), f"{rate:.4g}", f"{reached:.4g}", self.episodes])
        return buffer.getvalue()


def start_states(num_states: int, stride: int) -> np.ndarray:
    """Every ``stride``-th demo state from the first, and the one before the goal (the goal itself
    is the task already done).

    >>> start_states(12, 5).tolist()
    [0, 5, 10]
    >>> start_states(13, 5).tolist()
    [0, 5, 10, 11]

    :param num_states: the demonstration's T + 1 (>= 2).
    :param stride: states between two starts (>= 1).
    :raises ValueError: if ``stride`` < 1.
    """
    if stride < 1:
        raise ValueError(f"--demo-states-stride must be >= 1, got {stride}")
    states = list(range(0, num_states - 1, stride))
    if states[-1] != num_states - 2:
        states.append(num_states - 2)
    return np.array(states, dtype=np.int64)


def check_profile_settings(*, stride: int, episodes: int) -> None:
    """Refuse a stride or an episode count below 1, before anything is loaded or run.

    :param stride: states between two start states.
    :param episodes: episodes per start state.
    :raises ValueError: naming the option to fix.
    """
    start_states(2, stride)
    if episodes < 1:
        raise ValueError(f"--demo-states-episodes must be >= 1, got {episodes}")


def demo_state_profile(
    model: Any, env: TaskEnv, demo: Demonstration, *, rewarder: WaypointRewarder | None, stride: int, episodes: int,
    seed: int, deterministic: bool, curriculum_start: int | None = None,
) -> DemoStateProfile:
    """Run ``episodes`` episodes of ``model`` from every ``stride``-th state of ``demo``.

    Each episode lasts the task's episode length from the restored state, as a training episode
    started there does, and is scored against the demo's own path (a state restored from the demo
    lies on it: nothing to retarget, as in training).

    :param model: anything with SB3's ``predict``; its ``reset(from_demo_state=True)``, if it has a
        ``reset``, is called at the start of every episode.
    :param env: an unwrapped task env that restores simulator states (Meta-World, Fetch, robosuite).
    :param demo: the run's demonstration, with its simulator states and placement.
    :param rewarder: the run's rewarder, for the highest waypoint reached (None: not measured).
    :param stride: states between two start states.
    :param episodes: episodes per start state (>= 1).
    :param seed: seeds torch's sampling of stochastic actions from each start state (``seed +``
        the state's index), so that a state's result does not depend on the stride.
    :param deterministic: use the mean action.
    :param curriculum_start: the run's last demo-start position, kept for the plot.
    :raises ValueError: if the demo has no simulator states, the env restores none, ``stride`` < 1 or
        ``episodes`` < 1.
    """
    check_profile_settings(stride=stride, episodes=episodes)
    states = start_states(demo.num_states, stride)
    success, reached = np.zeros(len(states)), np.full(len(states), -1.0)
    for row, start in enumerate(states):
        played = play_from_demo_state(model, env, demo, int(start), episodes=episodes, seed=seed,
                                      deterministic=deterministic, keep_features=rewarder is not None)
        success[row] = float(np.mean([episode.success for episode in played]))
        if rewarder is not None:  # the restored state lies in its own box: only where the policy goes counts
            reached[row] = float(np.mean([highest_entered_waypoint(rewarder, episode.features[1:], from_demo_state=True)
                                          for episode in played]))
    return DemoStateProfile(states=states, success=success, mean_best_waypoint=reached, episodes=episodes,
                            num_states=demo.num_states, curriculum_start=curriculum_start)


def play_from_demo_state(
    model: Any, env: TaskEnv, demo: Demonstration, start: int, *, episodes: int, seed: int, deterministic: bool,
    keep_features: bool,
) -> list[Episode]:
    """Play ``episodes`` whole episodes of ``model`` from the demo's state ``start``, as training's demo starts do.

    :param model: anything with SB3's ``predict``; its ``reset(from_demo_state=True)``, if it has a
        ``reset``, is called at the start of every episode.
    :param env: an unwrapped task env that restores simulator states.
    :param demo: the demonstration, with its simulator states and placement.
    :param start: the index of the demo state to start from.
    :param episodes: how many episodes.
    :param seed: torch's sampling of stochastic actions is seeded with ``seed + start`` first.
    :param deterministic: use the mean action.
    :param keep_features: keep every state's features in the episodes.
    :raises ValueError: if the demo has no simulator states or the env restores none.
    """
    import torch

    if demo.simulator_states is None or demo.placement is None:
        raise ValueError(
            "the run's demonstration holds no simulator states to start episodes from: record it with "
            "`wayex demo record` on a Meta-World, Fetch or robosuite task"
        )
    torch.manual_seed(seed + start)
    played = []
    for _ in range(episodes):
        try:
            obs, _ = env.restore_simulator_state(demo.simulator_states[start], placement=demo.placement)
        except NotImplementedError as error:
            raise ValueError(f"no episode can start from a demo state here: {error}") from None
        if callable(getattr(model, "reset", None)):
            model.reset(from_demo_state=True)
        played.append(play_episode(model, env, obs, deterministic=deterministic, keep_features=keep_features))
    return played


def plot_demo_state_profile(result: DemoStateProfile, out_png: str | Path, *, title: str = "") -> None:
    """Success from each start state (bars) and the mean highest waypoint reached (line, right axis),
    the curriculum's last start marked.

    :param result: a :func:`demo_state_profile` output.
    :param out_png: where to write the figure (atomically).
    :param title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    gaps = np.diff(result.states)  # each bar as wide as its stride, the last two as close as they are
    width = 0.8 * np.append(gaps, gaps[-1:]) if len(gaps) else 0.8
    ax.bar(result.states, result.success, width=width, color="tab:blue", alpha=0.75, label="success rate")
    ax.set_ylim(0.0, 1.05)
    ax.set_xlim(-1, result.num_states)
    ax.set_xlabel(f"demo state the episode starts from (the goal is state {result.num_states - 1})")
    ax.set_ylabel(f"success rate ({result.episodes} episodes each)")
    if result.curriculum_start is not None and result.curriculum_start >= 0:
        ax.axvline(result.curriculum_start, color="red", linestyle="--", label="curriculum's last start")
    reached = np.where(result.mean_best_waypoint >= 0, result.mean_best_waypoint, np.nan)
    right = ax.twinx()
    right.plot(result.states, reached, color="tab:orange", marker=".", label="mean highest waypoint reached")
    right.plot([0, result.num_states - 1], [0, result.num_states - 1], color="tab:orange", linestyle=":", linewidth=0.8,
               label="the start state (no progress)")
    right.set_ylim(-1, result.num_states)
    right.set_ylabel("waypoint")
    handles = ax.get_legend_handles_labels()[0] + right.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", fontsize="small")
    ax.set_title(title + ("\n" if title else "") + f"mean success {result.mean_success:.2f} over the start states")
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def write_demo_state_profile(result: DemoStateProfile, stem: Path, *, title: str = "") -> tuple[Path, Path]:
    """Write ``<stem>.csv`` and ``<stem>.png``, each atomically.

    :param result: a :func:`demo_state_profile` output.
    :param stem: the path without its suffix.
    :param title: the figure's title.
    :return: the CSV's and the PNG's paths.
    """
    csv_path, png_path = stem.with_suffix(".csv"), stem.with_suffix(".png")
    write_text_atomic(csv_path, result.to_csv())
    plot_demo_state_profile(result, png_path, title=title)
    return csv_path, png_path

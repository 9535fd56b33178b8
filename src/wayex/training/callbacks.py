"""SB3 callbacks of a training run: evaluation, progress bar, waypoint logging (and, from
:mod:`wayex.training.learn`, the checkpoints)."""

from __future__ import annotations

import csv
import io
import math
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from wayex.curriculum import DemoStartSchedule, SigmaSchedule, started_from_demo
from wayex.forward_curriculum import PlacementPool
from wayex.io import write_text_atomic
from wayex.reward import WaypointRewarder
from wayex.tasks.base import TaskEnv
from wayex.training.evaluation import evaluate
from wayex.training.learn import CheckpointCallback  # with the others, where callers import it from
from wayex.training.plots import plot_learning_curve

EVAL_COLUMNS = (
    "timesteps", "success_demo", "success_sigma", "success_full", "mean_return", "sigma", "best_waypoint",
    "eval_best_waypoint", "eval_mean_best_waypoint", "wall_time", "demo_start", "forward_share", "forward_solved",
)
"""``evaluations.csv``'s columns. ``success_full``: success on the task's full start/goal
distribution, at the same placements in every run of a task (empty with ``eval_full_episodes`` 0);
``best_waypoint``: the highest waypoint box a training episode has
entered so far; ``eval_best_waypoint`` / ``eval_mean_best_waypoint``: the highest one this
evaluation's episodes at the demo's start/goal entered, and its mean over them (-1: none);
``demo_start``: with ``--demo-starts``, the demo state the curriculum starts its episodes from;
``forward_share`` / ``forward_solved``: with ``--forward-share``, the share of the training
episodes the forward curriculum's pool takes and the share of its placements solved (empty without)."""


FULL_DISTRIBUTION_SEED = 7_000_000
"""Placement seed of the first full-distribution evaluation episode (episode i: this + i), the same
for every run, so that the runs of a task are measured on the same placements."""


def _number(row: dict[str, Any], key: str) -> float:
    value = row.get(key)
    return -1.0 if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def evaluation_rank(row: dict[str, Any]) -> tuple[float, float, float]:
    """How evaluation rows are ranked for the run's best policy: success on the full start/goal
    distribution, then at the demo's start/goal, then (where both tie, 0 above all) how far along
    the demo the episodes got on average. A missing or empty value (an older row) ranks lowest.

    >>> evaluation_rank({"success_demo": 0.2, "eval_mean_best_waypoint": 30.0}) > evaluation_rank(
    ...     {"success_demo": 0.0, "eval_mean_best_waypoint": 80.0})
    True
    >>> evaluation_rank({"success_full": 0.5, "success_demo": 0.5}) > evaluation_rank(
    ...     {"success_full": 0.3, "success_demo": 1.0})
    True

    :param row: an ``evaluations.csv`` row.
    """
    return _number(row, "success_full"), float(row["success_demo"]), _number(row, "eval_mean_best_waypoint")


class EvaluationCallback(BaseCallback):
    """Every ``eval_freq`` steps: success at the demo's start/goal and at the current sigma.

    Rewrites ``evaluations.csv`` (atomically) and ``learning_curve.png`` after each evaluation.

    :param eval_env: a separate task env.
    :param run_dir: the run folder.
    :param eval_freq: env steps between evaluations.
    :param episodes: episodes per placement.
    :param demo_placement: the demo's start/goal placement.
    :param schedule: the knowledge-expansion state (for the current sigma), or None.
    :param deterministic: evaluate the mean action.
    :param seed: placement seed base.
    :param title: plot title.
    :param on_evaluation: called after each evaluation (saves the model and the rewarder state).
    :param policy: what to evaluate in place of the model (a HER model wrapped to read flat observations).
    :param rewarder: whose boxes measure how far along the demo the evaluation episodes get
        (``eval_best_waypoint``); None leaves those columns at -1.
    :param on_best: called with the row after an evaluation that ranks above every earlier one
        (:func:`evaluation_rank`; the first evaluation always does), after ``on_evaluation``:
        it saves the best policy.
    :param demo_starts: the demo-start curriculum (``--demo-starts``), whose start each row records; or None.
    :param forward: the forward curriculum's pool (``--forward-share``), whose share each row records; or None.
    :param full_episodes: episodes from the task's full start/goal distribution per evaluation
        (``success_full``; 0: none), from :data:`FULL_DISTRIBUTION_SEED` on.
    """

    state_key = "evaluation"
    """Its key in a checkpoint's ``state.pkl`` (see :class:`~wayex.training.curricula.Stateful`)."""
    state_file: str | None = None

    def __init__(
        self,
        *,
        eval_env: TaskEnv,
        run_dir: Path,
        eval_freq: int,
        episodes: int,
        demo_placement: np.ndarray,
        schedule: SigmaSchedule | None,
        deterministic: bool,
        seed: int,
        title: str,
        on_evaluation: Any = None,
        policy: Any = None,
        rewarder: WaypointRewarder | None = None,
        on_best: Callable[[dict[str, float]], None] | None = None,
        demo_starts: DemoStartSchedule | None = None,
        forward: PlacementPool | None = None,
        full_episodes: int = 0,
    ) -> None:
        super().__init__()
        self.forward = forward
        self.full_episodes = full_episodes
        self.rewarder = rewarder
        self.demo_starts = demo_starts
        self.on_best = on_best
        self.best_row: dict[str, float] | None = None
        self.eval_policy = policy
        self.eval_env = eval_env
        self.run_dir = run_dir
        self.eval_freq = eval_freq
        self.episodes = episodes
        self.demo_placement = demo_placement
        self.schedule = schedule
        self.deterministic = deterministic
        self.seed = seed
        self.title = title
        self.on_evaluation = on_evaluation
        self.rows: list[dict[str, float]] = []
        self.best_waypoint = -1
        self._start = time.time()
        self._elapsed_before = 0.0  # wall time of the attempts before a resume
        self._last_eval_step = 0
        self.final_evaluation = True  # evaluate the last step when training ends; off when it is stopped early

    @property
    def last_eval_step(self) -> int:
        """The step count of the latest evaluation (0 before the first)."""
        return self._last_eval_step

    def state_dict(self) -> dict[str, Any]:
        """The rows so far and the counters a resumed run continues (for a checkpoint)."""
        return {
            "rows": [dict(row) for row in self.rows],
            "best_waypoint": self.best_waypoint,
            "best_row": None if self.best_row is None else dict(self.best_row),
            "elapsed": self._elapsed_before + time.time() - self._start,
            "last_eval_step": self._last_eval_step,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`: the next row follows the saved ones, wall time goes on.

        :param state: a :meth:`state_dict` output.
        """
        self.rows = [dict(row) for row in state["rows"]]
        self.best_waypoint = int(state["best_waypoint"])
        self.best_row = state.get("best_row")  # a checkpoint written before the best policy was kept has none
        self._elapsed_before = float(state["elapsed"])
        self._last_eval_step = int(state["last_eval_step"])

    def _on_training_start(self) -> None:
        self._start = time.time()
        if self.rows:
            # a resumed run: its evaluations are in the checkpoint; drop any row written after it
            self._write_rows()
        else:
            self._evaluate()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("waypoint_episode")
            # an episode started from a later demo state (--demo-starts) reached its waypoints for free
            if episode is not None and not started_from_demo(info):
                self.best_waypoint = max(self.best_waypoint, episode["best_index"])
        if self.num_timesteps - self._last_eval_step >= self.eval_freq:
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        if self.final_evaluation and self.num_timesteps != self._last_eval_step:
            self._evaluate()

    def _evaluate(self) -> None:
        self._last_eval_step = self.num_timesteps
        sigma = self.schedule.sigma if self.schedule is not None else 0.0
        common = dict(episodes=self.episodes, demo_placement=self.demo_placement, deterministic=self.deterministic)
        at_demo = evaluate(self.eval_policy or self.model, self.eval_env, placement="demo", sigma=0.0, seed=self.seed,
                           rewarder=self.rewarder, **common)
        at_sigma = (
            evaluate(self.eval_policy or self.model, self.eval_env, placement="demo", sigma=sigma, seed=self.seed + 100_000, **common)
            if sigma > 0
            else at_demo  # the same placement: no need to play it twice
        )
        at_full = (
            evaluate(self.eval_policy or self.model, self.eval_env, placement="uniform", sigma=0.0,
                     seed=FULL_DISTRIBUTION_SEED, episodes=self.full_episodes, demo_placement=self.demo_placement,
                     deterministic=self.deterministic)
            if self.full_episodes > 0
            else None
        )
        row = {
            "timesteps": self.num_timesteps,
            "success_demo": at_demo.success_rate,
            "success_sigma": at_sigma.success_rate,
            "success_full": at_full.success_rate if at_full is not None else None,
            "mean_return": at_demo.mean_return,
            "sigma": sigma,
            "best_waypoint": self.best_waypoint,
            "eval_best_waypoint": at_demo.best_waypoint,
            "eval_mean_best_waypoint": round(at_demo.mean_best_waypoint, 2),
            "wall_time": round(self._elapsed_before + time.time() - self._start, 2),
            "demo_start": self.demo_starts.start if self.demo_starts is not None else None,
            "forward_share": round(self.forward.share, 4) if self.forward is not None else None,
            "forward_solved": round(self.forward.solved_share(), 4) if self.forward is not None else None,
        }
        self.rows.append(row)
        self.logger.record("eval/success_demo", at_demo.success_rate)
        self.logger.record("eval/success_sigma", at_sigma.success_rate)
        if at_full is not None:
            self.logger.record("eval/success_full", at_full.success_rate)
        self.logger.record("eval/mean_return", at_demo.mean_return)
        self._write_rows()
        if self.on_evaluation is not None:
            self.on_evaluation()
        if self.best_row is None or evaluation_rank(row) > evaluation_rank(self.best_row):
            self.best_row = dict(row)
            if self.on_best is not None:
                self.on_best(row)

    def _write_rows(self) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=EVAL_COLUMNS)
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomic(self.run_dir / "evaluations.csv", buffer.getvalue())
        plot_learning_curve(self.run_dir / "evaluations.csv", self.run_dir / "learning_curve.png", title=self.title)


class ProgressCallback(BaseCallback):
    """A rich progress bar: steps/s, training success rate (last 25 episodes), sigma, best waypoint,
    with ``--demo-starts`` the demo state the episodes start from, with ``--forward-share`` the share
    of the episodes the forward curriculum's pool takes.

    The success rate and best waypoint are those of the episodes that start from the start/goal;
    episodes started from a demo state have their own success rate,
    ``rollout/demo_start_success_rate`` in TensorBoard, beside ``wayex/demo_start``.

    :param total_steps: the run's budget.
    :param schedule: the knowledge-expansion state, or None.
    :param enabled: False makes it silent.
    :param demo_starts: the demo-start curriculum, or None.
    :param forward: the forward curriculum's pool, or None (the bar then shows the share it takes).
    """

    state_key = "progress"
    """Its key in a checkpoint's ``state.pkl`` (see :class:`~wayex.training.curricula.Stateful`)."""
    state_file: str | None = None

    def __init__(self, total_steps: int, schedule: SigmaSchedule | None, enabled: bool = True,
                 demo_starts: DemoStartSchedule | None = None, forward: PlacementPool | None = None) -> None:
        super().__init__()
        self.forward = forward
        self.total_steps = total_steps
        self.schedule = schedule
        self.enabled = enabled
        self.demo_starts = demo_starts
        self.successes: deque[bool] = deque(maxlen=25)
        self.best_waypoints: deque[int] = deque(maxlen=25)
        self.demo_start_successes: deque[bool] = deque(maxlen=25)
        self._progress: Any = None
        self._task: Any = None
        self._rate_mark = (0.0, 0)

    def state_dict(self) -> dict[str, Any]:
        """The recent episodes behind the training success rate (for a checkpoint)."""
        return {"successes": list(self.successes), "best_waypoints": list(self.best_waypoints),
                "demo_start_successes": list(self.demo_start_successes)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`.

        :param state: a :meth:`state_dict` output.
        """
        self.successes.extend(bool(x) for x in state["successes"])
        self.best_waypoints.extend(int(x) for x in state["best_waypoints"])
        self.demo_start_successes.extend(bool(x) for x in state.get("demo_start_successes", []))

    def _fields(self) -> dict[str, str]:
        now, steps = time.time(), self.num_timesteps
        mark_time, mark_steps = self._rate_mark
        rate = (steps - mark_steps) / (now - mark_time) if now > mark_time and steps > mark_steps else 0.0
        self._rate_mark = (now, steps)
        return {
            "sps": f"{rate:5.1f}",
            "success": f"{np.mean(self.successes) if self.successes else 0.0:.2f}",
            "sigma": f"{self.schedule.sigma:.3f}" if self.schedule is not None else "-",
            "waypoint": f"{max(self.best_waypoints)}" if self.best_waypoints else "-",
            "demo_start": f"{self.demo_starts.start}" if self.demo_starts is not None else "-",
            "forward": f"{self.forward.share:.2f}" if self.forward is not None else "-",
        }

    def _on_training_start(self) -> None:
        if not self.enabled:
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._progress = Progress(
            BarColumn(bar_width=20),
            MofNCompleteColumn(),
            TextColumn("{task.fields[sps]} steps/s"),
            TextColumn("success {task.fields[success]}"),
            TextColumn("sigma {task.fields[sigma]}"),
            TextColumn("waypoint {task.fields[waypoint]}"),
            *([TextColumn("demo start {task.fields[demo_start]}")] if self.demo_starts is not None else []),
            *([TextColumn("pool share {task.fields[forward]}")] if self.forward is not None else []),
            TimeRemainingColumn(),
        )
        self._progress.start()
        self._rate_mark = (time.time(), self.num_timesteps)
        self._task = self._progress.add_task("train", total=self.total_steps, completed=self.num_timesteps, **self._fields())

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done and started_from_demo(info):
                self.demo_start_successes.append(bool(info.get("is_success", False)))
                self.logger.record("rollout/demo_start_success_rate", float(np.mean(self.demo_start_successes)))
            elif done:
                self.successes.append(bool(info.get("is_success", False)))
                episode = info.get("waypoint_episode")
                if episode is not None:
                    self.best_waypoints.append(episode["best_index"])
                self.logger.record("rollout/train_success_rate", float(np.mean(self.successes)))
        if self.demo_starts is not None:
            self.logger.record("wayex/demo_start", self.demo_starts.start)
        if self._progress is not None and self.n_calls % 250 == 0:
            self._progress.update(self._task, completed=self.num_timesteps, **self._fields())
        return True

    def _on_training_end(self) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=self.num_timesteps, **self._fields())
            self._progress.stop()
            self._progress = None


class WaypointLoggingCallback(BaseCallback):
    """Logs the rewarder's thresholds and each episode's waypoint progress to TensorBoard.

    :param rewarder: the run's rewarder.
    """

    def __init__(self, rewarder: Any) -> None:
        super().__init__()
        self.rewarder = rewarder

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            episode = info.get("waypoint_episode")
            if episode is not None:
                self.logger.record_mean("wayex/episode_best_waypoint", episode["best_index"])
                self.logger.record_mean("wayex/episode_mean_waypoint_value", episode["mean_value"])
        if self.n_calls % 1000 == 0:
            thresholds = self.rewarder.thresholds / self.rewarder.initial_thresholds
            self.logger.record("wayex/threshold_growth_mean", float(np.mean(thresholds)))
            self.logger.record("wayex/threshold_growth_max", float(np.max(thresholds)))
        return True


__all__ = ["CheckpointCallback", "EvaluationCallback", "ProgressCallback", "WaypointLoggingCallback", "evaluation_rank"]

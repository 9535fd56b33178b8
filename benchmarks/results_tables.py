"""The tables of docs/results.md, computed from the committed run files under docs/results/.

Every number in the tables comes from a file committed under ``docs/results/``: a run folder's
``evaluations.csv`` (read with :func:`wayex.training.plots.read_evaluations`), a run folder's
``best.json`` and ``wayex eval`` JSONs (``eval_seed*_n*.json``), a benchmark script's JSON
(``benchmarks/<task>.py`` writes ``docs/results/<name>.json``) or a sweep's ``summary.csv``.
Nothing is trained or evaluated here.

    python benchmarks/results_tables.py > /tmp/tables.md       # print every table as Markdown
    python benchmarks/results_tables.py --check docs/results.md  # exit 1 if the page's tables differ
    python benchmarks/results_tables.py --update docs/results.md # rewrite the page's blocks in place

Each table (and each note computed with it) is printed after a marker line
``<!-- results_tables: NAME -->`` and ends at the next blank line; ``--check`` compares each such
block of the page with the block printed here.

Columns:

* **steps to 80 %**: the first evaluation (10 stochastic episodes at the demo's start/goal, every
  5,000 env steps) with success >= 0.8; otherwise "not reached" and the best evaluation (the
  first with the highest success).
* **steps**: env steps trained (a run stopped with Ctrl-C past its last evaluation: its
  ``summary.json``'s).
* **final / best**: the last evaluation's success at the demo's start/goal, and the best one's.
* **best policy, new episodes**: ``wayex eval RUN --best --episodes N`` (stochastic) of the policy
  of the step named, at the demo's start/goal (``placements.demo``); "last" is the run's final policy.
* **full distribution**: success on the task's full start/goal distribution: the ``success_full``
  column of ``evaluations.csv`` where a run recorded it (final / best), else the
  ``full_distribution`` entry of the ``wayex eval`` JSONs; "not measured" where neither exists.
* **wall-clock**: the ``wall_time`` column of ``evaluations.csv`` at the first 80 % evaluation ("to
  80 %") and at the run's last evaluation ("run"), in minutes (counted from the run's start, resumes included; a branch
  of a checkpoint counts its parent's time too); a benchmark JSON has the run's total only
  (``wall_time_s``). All runs were on a 2-core CPU machine (no GPU).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from wayex.training.plots import read_evaluations  # noqa: E402

RESULTS = ROOT / "docs" / "results"
LINK_PREFIX = "results/"  # links as seen from docs/results.md
MARKER = "<!-- results_tables: {} -->"


# --------------------------------------------------------------------------------------------- logs


@dataclass
class Log:
    """One run's evaluations: env steps, success at the demo's start/goal, and what else was recorded."""

    steps: list[float]
    success: list[float]
    wall: list[float] | None = None          # per evaluation, seconds from the run's start
    total_wall: float | None = None          # seconds, where only the total is known
    success_full: list[float] | None = None  # success on the full start/goal distribution, where recorded
    total_steps: float | None = None         # env steps trained, where a run stopped past its last evaluation

    @property
    def trained(self) -> float:
        return max(self.steps[-1], self.total_steps or 0)


def csv_log(*paths: str) -> Log:
    """The evaluations of one run from one or more ``evaluations*.csv`` (relative to docs/results/),
    in order: each later file adds its rows past the last step of the ones before (a run trained on,
    or a branch of its checkpoint)."""
    rows: list[dict[str, float]] = []
    for p in paths:
        new = read_evaluations(RESULTS / p)
        last = rows[-1]["timesteps"] if rows else -math.inf
        for r in new:
            if r["timesteps"] > last:
                rows.append(r)
            else:  # the overlap must be the same evaluation
                old = next(o for o in rows if o["timesteps"] == r["timesteps"])
                if old["success_demo"] != r["success_demo"]:
                    raise ValueError(f"{p}: step {r['timesteps']:.0f} differs from the log before it")
    full = [r.get("success_full", math.nan) for r in rows]
    summary = (RESULTS / paths[-1]).parent / "summary.json"  # the steps a run stopped at (Ctrl-C)
    total = json.loads(summary.read_text())["timesteps"] if summary.exists() else None
    return Log(steps=[r["timesteps"] for r in rows], success=[r["success_demo"] for r in rows],
               wall=[r["wall_time"] for r in rows],
               success_full=full if any(math.isfinite(x) for x in full) else None, total_steps=total)


def bench_log(name: str, variant: str, seed: int) -> Log:
    """One run of a benchmark script's JSON (``docs/results/<name>``)."""
    data = json.loads((RESULTS / name).read_text())
    (run,) = [r for r in data["runs"] if r["variant"] == variant and r["seed"] == seed]
    return Log(steps=[float(t) for t in run["timesteps"]], success=[float(s) for s in run["success_demo"]],
               total_wall=run.get("wall_time_s"))


def sweep_log(summary: str, cell: str) -> Log:
    """One cell of a sweep's ``summary.csv``."""
    with open(RESULTS / summary, newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r["cell"] == cell]
    if not rows:
        raise ValueError(f"{summary}: no cell {cell}")
    return Log(steps=[float(r["timesteps"]) for r in rows], success=[float(r["success_demo"]) for r in rows],
               wall=[float(r["wall_time"]) for r in rows])


# ------------------------------------------------------------------------------------------- format


def k(steps: float) -> str:
    """45000 -> '45k', 102448 -> '102.4k'."""
    return f"{steps / 1000:.0f}k" if steps % 1000 == 0 else f"{steps / 1000:.1f}k"


def rate(x: float) -> str:
    """A success rate of 10 evaluation episodes."""
    return f"{x:.1f}"


def minutes(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds / 60:.0f}"


def first_at_least(log: Log, bar: float = 0.8) -> int | None:
    return next((i for i, s in enumerate(log.success) if s >= bar), None)


def best_index(values: list[float]) -> int:
    """The first evaluation with the highest value."""
    top = max(values)
    return next(i for i, v in enumerate(values) if v == top)


# --------------------------------------------------------------------------------------------- rows


@dataclass
class Eval:
    """A ``wayex eval`` JSON of a run folder, and the step of the policy it evaluated.

    ``policy`` is "best" (the step in the folder's ``best.json``), "last" (the step in the folder's
    ``summary.json`` where it has one) or a step such as "900k" that the file's name carries.
    """

    path: str
    policy: str = "best"

    def label(self) -> str:
        folder = (RESULTS / self.path).parent
        if self.policy == "best":
            return k(json.loads((folder / "best.json").read_text())["timesteps"])
        if self.policy == "last":
            summary = folder / "summary.json"
            return f"last ({k(json.loads(summary.read_text())['timesteps'])})" if summary.exists() else "last"
        return self.policy

    def placements(self) -> dict:
        data = json.loads((RESULTS / self.path).read_text())
        if data.get("deterministic"):
            raise ValueError(f"{self.path}: the tables use stochastic evaluations only")
        return data["placements"]


def eval_cell(e: Eval, placement: str) -> str:
    p = e.placements()[placement]
    hits = round(p["success_rate"] * p["episodes"])
    return f"{e.label()}: {p['success_rate']:.2f} ({hits}/{p['episodes']})"


@dataclass
class Row:
    config: str       # Markdown; printed on the first of consecutive rows with the same text
    seed: str
    log: Log
    files: list[str]  # paths under docs/results/
    evals: list[Eval] = field(default_factory=list)

    def cells(self) -> list[str]:
        log = self.log
        reached = first_at_least(log)
        if reached is not None:
            to80 = k(log.steps[reached])
        elif max(log.success) > 0:
            b = best_index(log.success)
            to80 = f"not reached (best {rate(log.success[b])} at {k(log.steps[b])})"
        else:
            to80 = "not reached (no success)"
        b = best_index(log.success)
        final_best = f"{rate(log.success[-1])} / {rate(log.success[b])}"
        new_eps = "; ".join(eval_cell(e, "demo") for e in self.evals) or "-"
        if log.success_full is not None:
            full = [x for x in log.success_full if math.isfinite(x)]
            fb = best_index(full)
            full_cell = f"{rate(full[-1])} / {rate(full[fb])} (final / best)"
        elif self.evals:
            full_cell = "; ".join(eval_cell(e, "full_distribution") for e in self.evals)
        else:
            full_cell = "not measured"
        if log.wall is not None:
            wall = f"run: {minutes(log.wall[-1])}"
            if reached is not None:
                wall = f"to 80 %: {minutes(log.wall[reached])} · " + wall
        else:  # a benchmark JSON keeps the run's total only
            wall = f"run: {minutes(log.total_wall)}"
        files = ", ".join(f"[{f.rstrip('/')}]({LINK_PREFIX}{f})" for f in self.files)
        return [self.seed, k(log.trained), to80, final_best, new_eps, full_cell, wall, files]


HEADER = ["configuration", "seed", "steps", "steps to 80 % at the demo", "final / best at the demo",
          "`wayex eval`, new episodes: at the demo", "full distribution", "wall-clock, min", "files"]


def table(rows: list[Row]) -> str:
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    previous = None
    for row in rows:
        config = row.config if row.config != previous else ""
        previous = row.config
        lines.append("| " + " | ".join([config] + row.cells()) + " |")
    return "\n".join(lines)


CONTROL_HEADER = ["method (needs)", "seed", "steps", "steps to 80 % at the demo", "final / best at the demo",
                  "wall-clock, min", "files"]


def control_table(rows: list[Row]) -> str:
    """The door-open controls: no ``wayex eval`` JSONs, so no columns for them."""
    lines = ["| " + " | ".join(CONTROL_HEADER) + " |", "|" + "---|" * len(CONTROL_HEADER)]
    previous = None
    for row in rows:
        c = row.cells()
        config = row.config if row.config != previous else ""
        previous = row.config
        lines.append("| " + " | ".join([config, c[0], c[1], c[2], c[3], c[6], c[7]]) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------- the runs

OLD_DOOR = ("the first defaults (until 2026-12-14: 5 cm boxes, no observed score, no near slope): "
            "`python benchmarks/door_open.py --steps 100000 --seeds 0 1 2`")


def door_open() -> list[Row]:
    cfg = ("`wayex train door-open` (`wayex` preset; run as `python benchmarks/door_open.py --name door_open_observe "
           "--variants wayex-observe-slope`)")
    rows = [Row(cfg, str(s), bench_log("door_open_observe.json", "wayex-observe-slope", s), ["door_open_observe.json"])
            for s in (0, 1, 2)]
    rows += [Row(OLD_DOOR, str(s), bench_log("door_open.json", "wayex-bound", s), ["door_open.json"]) for s in (0, 1, 2)]
    rows.append(Row("the same with `--target paper` (the paper's literal target; variant `wayex-paper`)", "0",
                    bench_log("door_open.json", "wayex-paper", 0), ["door_open.json"]))
    return rows


def door_open_controls() -> list[Row]:
    rows = [Row("SAC (S): SAC on the sparse reward alone (nothing)", str(s), bench_log("door_open.json", "sac-sparse", s),
                ["door_open.json"]) for s in (0, 1)]
    for variant, name in (("wayex-bound", "WayEx, first defaults (one state-only demo)"),
                          ("sac-sparse", "SAC (S) (nothing)"),
                          ("sac-dense", "SAC (D) (the task's dense reward)"),
                          ("her", "HER (nothing)"),
                          ("sac-rb", "SAC + RB (one demo with actions)"),
                          ("sac-mcac", "SAC + MCAC (one demo with actions)"),
                          ("awac", "AWAC (one demo with actions, 25k pre-training steps)"),
                          ("awac-mcac", "AWAC + MCAC (as AWAC)")):
        rows.append(Row(name + ", `door_open_baselines`", "0", bench_log("door_open_baselines.json", variant, 0),
                        ["door_open_baselines.json"]))
    for method, name in (("wayex-bound", "WayEx, first defaults"), ("sac-sparse", "SAC (S)"), ("sac-dense", "SAC (D)")):
        for s in (0, 1):
            rows.append(Row(name + ", sweep `quick_door_pick`", str(s),
                            sweep_log("quick_door_pick/summary.csv", f"door-open__{method}__s{s}"),
                            ["quick_door_pick/summary.csv"]))
    return rows


def peg_insert_side() -> list[Row]:
    s2_preset = ("`wayex train peg-insert-side --seed 2` (`wayex` preset: `--target-entropy 0 --near-window 13 "
                 "--inside-progress 1 --demo-starts 0.5 --demo-start-min-success 0.1 --fast-update`; run with "
                 "those options to 450k, then trained on with `wayex train --resume`)")
    return [
        Row("`wayex train peg-insert-side --seed 0` (`wayex` preset: the task's own settings, 800k budget; stopped)", "0",
            csv_log("peg_insert_side_task_settings_s0/evaluations.csv"), ["peg_insert_side_task_settings_s0/"],
            [Eval("peg_insert_side_task_settings_s0/eval_seed12345_n20_best.json")]),
        Row(s2_preset, "2",
            csv_log("peg_insert_side_demo_starts_min01_s2/evaluations_to_540k.csv",
                    "peg_insert_side_demo_start_target_entropy_s2/control/evaluations.csv"),
            ["peg_insert_side_demo_starts_min01_s2/", "peg_insert_side_demo_start_target_entropy_s2/control/"],
            [Eval("peg_insert_side_demo_start_target_entropy_s2/control/eval_seed12345_n50_best.json"),
             Eval("peg_insert_side_demo_start_target_entropy_s2/control/eval_seed12345_n50.json", "last (820k)")]),
        Row("the same run's checkpoint at 544k trained on with `--demo-start-target-entropy -4` (a branch)", "2",
            csv_log("peg_insert_side_demo_starts_min01_s2/evaluations_to_540k.csv",
                    "peg_insert_side_demo_start_target_entropy_s2/lower_entropy/evaluations.csv"),
            ["peg_insert_side_demo_start_target_entropy_s2/"],
            [Eval("peg_insert_side_demo_start_target_entropy_s2/lower_entropy/eval_seed12345_n50_best.json"),
             Eval("peg_insert_side_demo_start_target_entropy_s2/lower_entropy/eval_seed12345_n50.json", "last")]),
        Row("before the task had settings of its own, given: `--target-entropy 0 --near-window 13 --inside-progress 1 "
            "--demo-starts 0.5` (the curriculum at its library default, 0.2), trained on with `--resume`", "2",
            csv_log("peg_insert_side_demo_starts_s2_850k/evaluations_to_930k.csv"),
            ["peg_insert_side_demo_starts_s2/", "peg_insert_side_demo_starts_s2_550k/", "peg_insert_side_demo_starts_s2_850k/"],
            [Eval("peg_insert_side_demo_starts_s2_850k/eval_seed12345_n50_best.json"),
             Eval("peg_insert_side_demo_starts_s2_850k/eval_seed12345_n50_best_900k.json", "900k")]),
        Row("the same with `--demo-starts 0.25`", "2", csv_log("peg_insert_side_demo_starts_025_s2/evaluations.csv"),
            ["peg_insert_side_demo_starts_025_s2/"],
            [Eval("peg_insert_side_demo_starts_025_s2/eval_seed12345_n20_best.json")]),
        Row("no demo starts: `--target-entropy 0 --near-window 13 --inside-progress 1`", "2",
            csv_log("peg_insert_side_s2_rs_lift_settings/evaluations.csv"), ["peg_insert_side_s2_rs_lift_settings/"]),
        Row("older defaults (library defaults, no task settings): `wayex train peg-insert-side --steps N --seed S`", "0",
            csv_log("peg_insert_side_defaults/evaluations.csv"), ["peg_insert_side_defaults/"]),
        Row("older defaults (library defaults, no task settings): `wayex train peg-insert-side --steps N --seed S`", "1",
            csv_log("peg_insert_side_s1_120k/evaluations.csv"), ["peg_insert_side_s1_120k/"]),
        Row("older defaults (library defaults, no task settings): `wayex train peg-insert-side --steps N --seed S`", "2",
            csv_log("peg_insert_side_s2_150k/evaluations.csv"), ["peg_insert_side_s2_150k/"]),
    ]


PEG_DIAGNOSTICS = ["peg_insert_side_s2_pink", "peg_insert_side_s2_pink_from_152k", "peg_insert_side_s2_red_from_220k",
                   "peg_insert_side_s2_white_300k_to_360k", "peg_insert_side_s2_injected_lift_from_300k"]


def peg_diagnostics_note() -> str:
    """One line on the seed-2 diagnostics without demo starts (colored noise, a hand-written lift)."""
    logs = {d: csv_log(f"{d}/evaluations.csv") for d in PEG_DIAGNOSTICS}
    top = max(max(log.success) for log in logs.values())
    longest = max(log.steps[-1] for log in logs.values())
    links = ", ".join(f"[{d.removeprefix('peg_insert_side_')}]({LINK_PREFIX}{d}/)" for d in PEG_DIAGNOSTICS)
    return (f"Diagnostic runs and branches of seed 2 without demo starts (pink and red exploration noise, a "
            f"hand-written lift in the training roll-outs; up to {k(longest)} steps): best success at the demo "
            f"in any evaluation {rate(top)} ({links}).")


def assembly() -> list[Row]:
    cfg = "`wayex train assembly` (`wayex` preset: `--demo-starts 0.5`, 150k)"
    bench_cfg = cfg[:-1] + "; seeds 0 and 1 as `python benchmarks/assembly.py --variants wayex-demo-starts`)"
    return [
        Row(bench_cfg, "0", csv_log("assembly_demo_starts_s0/evaluations.csv"), ["assembly_demo_starts_s0/"],
            [Eval("assembly_demo_starts_s0/eval_seed12345_n20_best.json"),
             Eval("assembly_demo_starts_s0/eval_seed12345_n20.json", "last")]),
        Row(bench_cfg, "1", csv_log("assembly_demo_starts_s1/evaluations.csv"), ["assembly_demo_starts_s1/"],
            [Eval("assembly_demo_starts_s1/eval_seed12345_n20_best.json")]),
        Row(bench_cfg, "2", csv_log("assembly_task_settings_s2/evaluations.csv"), ["assembly_task_settings_s2/"],
            [Eval("assembly_task_settings_s2/eval_seed12345_n20_best.json")]),
        Row(bench_cfg, "3 (stopped)", csv_log("assembly_task_settings_s3/evaluations.csv"), ["assembly_task_settings_s3/"]),
        Row("older defaults, no demo starts: `wayex train assembly --steps 100000`", "0",
            csv_log("assembly_100k/evaluations.csv"), ["assembly_100k/", "assembly_eval_reach_100k/", "assembly_defaults/"]),
        Row("the same with the nut height at weight 3 (`--feature-scale 1 1 1 1 1 3 2`)", "0",
            csv_log("assembly_nut_height/evaluations.csv"), ["assembly_nut_height/", "assembly_nut_height_pink/"]),
        Row("control: SAC (S) with the same demo starts (`--variants sac-sparse-demo-starts`)", "0",
            csv_log("assembly_sac_sparse_demo_starts_s0/evaluations.csv"), ["assembly_sac_sparse_demo_starts_s0/"],
            [Eval("assembly_sac_sparse_demo_starts_s0/eval_seed12345_n20_best.json")]),
        Row("control: SAC (S) with the same demo starts (`--variants sac-sparse-demo-starts`)", "1",
            csv_log("assembly_sac_sparse_demo_starts_s1/evaluations.csv"), ["assembly_sac_sparse_demo_starts_s1/"]),
    ]


def pick_and_place() -> list[Row]:
    cfg = ("`wayex train pick-and-place` (`wayex` preset: entropy target -2; run as `python benchmarks/pick_and_place.py "
           "--name pick_and_place_te2 -- --target-entropy -2`)")
    rows = [Row(cfg, str(s), bench_log("pick_and_place_te2.json", "wayex-bound", s), ["pick_and_place_te2.json"])
            for s in (0, 1, 2)]
    te0 = "older defaults, entropy target 0: `python benchmarks/pick_and_place.py --name NAME --seeds S`"
    rows += [Row(te0, "0", bench_log("pick_and_place_defaults.json", "wayex-bound", 0), ["pick_and_place_defaults.json"]),
             Row(te0, "1", bench_log("pick_and_place_s1.json", "wayex-bound", 1), ["pick_and_place_s1.json"]),
             Row(te0, "2", bench_log("pick_and_place_s2.json", "wayex-bound", 2), ["pick_and_place_s2.json"]),
             Row("the same with `--inside-progress 1`", "2", bench_log("pick_and_place_progress.json", "wayex-bound", 2),
                 ["pick_and_place_progress.json"]),
             Row("the first defaults (5 cm boxes, no observed score, no near slope): "
                 "`python benchmarks/pick_and_place.py --steps 30000`", "0", bench_log("pick_and_place.json", "wayex-bound", 0), ["pick_and_place.json"]),
             Row("control: SAC (S), entropy target -2", "1", bench_log("pick_and_place_te2_sac.json", "sac-sparse", 1),
                 ["pick_and_place_te2_sac.json"]),
             Row("control: SAC (S), entropy target 0", "0", bench_log("pick_and_place_defaults.json", "sac-sparse", 0),
                 ["pick_and_place_defaults.json"]),
             Row("control: SAC (S) (`python benchmarks/pick_and_place.py --steps 30000`)", "0", bench_log("pick_and_place.json", "sac-sparse", 0),
                 ["pick_and_place.json"])]
    return rows


def rs_door() -> list[Row]:
    cfg = "`wayex train rs-door` (`wayex` preset; run as `python benchmarks/rs_door.py --name rs_door_defaults`)"
    rows = [Row(cfg, str(s), bench_log("rs_door_defaults.json", "wayex-bound", s), ["rs_door_defaults.json"])
            for s in (0, 1, 2)]
    rows += [Row("the same with the gripper at full weight (`--feature-scale 1 1 1 0.32 1`)", "2",
                 bench_log("rs_door_gripper.json", "wayex-bound", 2), ["rs_door_gripper.json"]),
             Row("the same with the entropy target 0 (`--target-entropy 0`)", "0",
                 bench_log("rs_door_te0.json", "wayex-bound", 0), ["rs_door_te0.json"])]
    rows += [Row("control: SAC (S)", str(s), bench_log("rs_door_defaults.json", "sac-sparse", s), ["rs_door_defaults.json"])
             for s in (0, 1, 2)]
    return rows


def rs_lift() -> list[Row]:
    cfg = ("`wayex train rs-lift` (`wayex` preset: `--near-window 5 --inside-progress 1`, entropy target 0; "
           "seeds 0 and 1 run as `python benchmarks/rs_lift.py --name rs_lift_nw_progress` with those options)")
    return [
        Row(cfg, "0", bench_log("rs_lift_nw_progress.json", "wayex-bound", 0), ["rs_lift_nw_progress.json"]),
        Row(cfg, "1", bench_log("rs_lift_nw_progress.json", "wayex-bound", 1), ["rs_lift_nw_progress.json"]),
        Row(cfg, "2", bench_log("rs_lift_s2.json", "wayex-bound", 2), ["rs_lift_s2.json"]),
        Row("older: entropy target 0 and `--near-window 5` only", "0",
            bench_log("rs_lift_near_window.json", "wayex-bound", 0), ["rs_lift_near_window.json"]),
        Row("older: entropy target 0 only (with the yaw and tilt features)", "0",
            bench_log("rs_lift_yaw.json", "wayex-bound", 0), ["rs_lift_yaw.json"]),
        Row("older: entropy target 0 only (before the yaw and tilt features)", "0",
            bench_log("rs_lift_defaults.json", "wayex-bound", 0), ["rs_lift_defaults.json"]),
        Row("older: entropy target 0 only (before the yaw and tilt features)", "1",
            bench_log("rs_lift_te0.json", "wayex-bound", 1), ["rs_lift_te0.json"]),
        Row("control: SAC (S), entropy target 0", "0", bench_log("rs_lift_nw_progress.json", "sac-sparse", 0),
            ["rs_lift_nw_progress.json"]),
        Row("control: SAC (S), entropy target 0, before the yaw and tilt features", "0",
            bench_log("rs_lift_defaults.json", "sac-sparse", 0), ["rs_lift_defaults.json"]),
    ]


FULL_HEADER = ["configuration", "seed", "steps", "steps to 80 % on the full distribution", "final / best, full distribution",
               "full distribution after its first 80 %: mean / min", "steps to 80 % at the demo", "final / best at the demo", "final sigma", "wall-clock, min", "files"]


def full_distribution_table(rows: list[tuple[str, str, str]]) -> str:
    """Runs that record ``success_full`` while they train: (configuration, seed, evaluations.csv under docs/results/)."""
    lines = ["| " + " | ".join(FULL_HEADER) + " |", "|" + "---|" * len(FULL_HEADER)]
    previous = None
    for config, seed, path in rows:
        evaluations = read_evaluations(RESULTS / path)
        steps = [r["timesteps"] for r in evaluations]
        cells = []
        for key, fmt in (("success_full", "{:.2f}"), ("success_demo", "{:.1f}")):  # 20 and 10 episodes
            values = [r[key] for r in evaluations]
            reached = next((i for i, x in enumerate(values) if x >= 0.8), None)
            b = best_index(values)
            cells.append(k(steps[reached]) if reached is not None else
                         (f"not reached (best {fmt.format(values[b])} at {k(steps[b])})" if max(values) > 0
                          else "not reached (no success)"))
            cells.append(f"{fmt.format(values[-1])} / {fmt.format(values[b])}")
            if key == "success_full":  # whether the bar, once reached, was held
                after = values[reached + 1:] if reached is not None else []
                cells.append(f"{sum(after) / len(after):.2f} / {min(after):.2f} ({len(after)} evaluations)" if after else "-")
        folder = path.rsplit("/", 1)[0]
        lines.append("| " + " | ".join([config if config != previous else "", seed, k(steps[-1]), *cells,
                                        f"{evaluations[-1]['sigma']:.3g}", f"run: {minutes(evaluations[-1]['wall_time'])}",
                                        f"[{folder}]({LINK_PREFIX}{folder}/)"]) + " |")
        previous = config
    return "\n".join(lines)


RANGE_RULE = ("`wayex train door-open --expansion-sigma-unit range --expansion-sigma-step 0.02 --expansion-window 10 "
              "--expansion-min-success 0.6 --torch-threads 1`")


FULL_SHARE_ONE = "`wayex train door-open --expansion-full-share 1 --torch-threads 1`"
FULL_SHARE_HALF = ("`wayex train door-open --expansion-full-share 0.5 --expansion-sigma-unit range --expansion-sigma-step 0.02 "
                   "--expansion-window 10 --expansion-min-success 0.6 --torch-threads 1`")
FORWARD = "`wayex train door-open --forward-share 0.8 --torch-threads 1`"
FORWARD_DEMO_STARTS = "`wayex train door-open --demo-starts 0.5 --forward-share 0.8 --torch-threads 1`"
FORWARD_DEMO_STARTS_NO_FAR = "`wayex train door-open --demo-starts 0.5 --forward-share 0.8 --no-far-bootstrap --torch-threads 1`"
FORWARD_DEMO_STARTS_ADVANCE = "`wayex train door-open --demo-starts 0.5 --forward-share 0.8 --floor-on advance --torch-threads 1`"
SPARSE_FORWARD_DEMO_STARTS = ("`wayex train door-open --method sac-sparse --demo-starts 0.5 --forward-share 0.8 --torch-threads 1` "
                              "(SAC (S), the control: the same curricula and demo, no waypoint reward)")
MCAC_FORWARD_DEMO_STARTS = ("`wayex train door-open --method sac-mcac --demo-starts 0.5 --forward-share 0.8 --torch-threads 1` "
                            "(SAC + MCAC, a control that reads the demo's actions: the same curricula and demo)")
CROSSQ_FORWARD_DEMO_STARTS = "`wayex train door-open --algo crossq --demo-starts 0.5 --forward-share 0.8 --torch-threads 1`"
FORWARD_DEMO_STARTS_MC = "`wayex train door-open --demo-starts 0.5 --forward-share 0.8 --mc-bound --torch-threads 1`"
AWAC_FORWARD_DEMO_STARTS = ("`wayex train door-open --method awac --demo-starts 0.5 --forward-share 0.8 --torch-threads 1` "
                            "(AWAC, a control that reads the demo's actions: 25k pre-training steps on it, the same curricula)")


def full_distribution_runs() -> list[tuple[str, str, str]]:
    """(configuration, seed, evaluations.csv) of every committed run that records ``success_full``."""
    variants = [(RANGE_RULE, "door_open_range_s{}"), (FULL_SHARE_HALF, "door_open_full05range_s{}"),
                (FULL_SHARE_ONE, "door_open_full1_s{}"), (FORWARD, "door_open_fc08_s{}"),
                (FORWARD_DEMO_STARTS, "door_open_ds05fc08_s{}"), (FORWARD_DEMO_STARTS_NO_FAR, "door_open_ds05fc08_nofar_s{}"),
                (FORWARD_DEMO_STARTS_ADVANCE, "door_open_ds05fc08_advance_s{}"),
                (FORWARD_DEMO_STARTS_MC, "door_open_ds05fc08_mc_s{}"),
                (CROSSQ_FORWARD_DEMO_STARTS, "door_open_crossq_ds05fc08_s{}"),
                (SPARSE_FORWARD_DEMO_STARTS, "door_open_sac_sparse_ds05fc08_s{}"),
                (MCAC_FORWARD_DEMO_STARTS, "door_open_sac_mcac_ds05fc08_s{}"),
                (AWAC_FORWARD_DEMO_STARTS, "door_open_awac_ds05fc08_s{}")]
    return [(config, str(s), f"{folder.format(s)}/evaluations.csv") for config, folder in variants for s in (0, 1, 2)
            if (RESULTS / folder.format(s) / "evaluations.csv").is_file()]


def curricula_runs(task: str) -> list[tuple[str, str, str]]:
    """(configuration, seed, evaluations.csv) of the committed runs of RFCL's two curricula
    (``--demo-starts 0.5 --forward-share 0.8``, the ``wayex`` preset otherwise, its task's own
    settings included) on ``task``, with the floor on every transition and then on advances only
    (``--floor-on advance``), each without and with the demo retargeted (``--retarget``) and
    with the Monte-Carlo bound (``--mc-bound``), without the task's own settings
    (``--no-task-defaults``), and with RFCL's stricter demo-start rules, with its dynamic time limit
    (:data:`RFCL_START_RULES`) and without (:data:`RFCL_COUNTING`), and with the hand's height
    weighed twice (:data:`HAND_HEIGHT_WEIGHT`); then the task's controls on the same curricula
    (:data:`CURRICULA_CONTROLS`).

    :param task: a task other than door-open (whose runs are in :func:`full_distribution_runs`).
    """
    folder = task.replace("-", "_") + "_ds05fc08{}_s{}"
    rows = []
    variants = [("", ""), (" --retarget", "_retarget"), (" --floor-on advance", "_advance"),
                (" --floor-on advance --retarget", "_advance_retarget"),
                (" --floor-on advance --mc-bound", "_advance_mc"),
                (" --floor-on advance --no-task-defaults", "_advance_notask"),
                (" --floor-on advance " + RFCL_START_RULES, "_advance_rfcl"),
                (" --floor-on advance " + RFCL_COUNTING, "_advance_rfcl_notl")]
    if task in HAND_HEIGHT_WEIGHT:
        variants.append((" --floor-on advance " + HAND_HEIGHT_WEIGHT[task], "_advance_zw2"))
    for option, suffix in variants:
        config = f"`wayex train {task} --demo-starts 0.5 --forward-share 0.8{option} --torch-threads 1`"
        rows += [(config, str(s), f"{folder.format(suffix, s)}/evaluations.csv") for s in (0, 1, 2)
                 if (RESULTS / folder.format(suffix, s) / "evaluations.csv").is_file()]
    for name, pattern in CURRICULA_CONTROLS.get(task, ()):
        config = f"`wayex train {task} --method {name} --demo-starts 0.5 --forward-share 0.8 --torch-threads 1` (a control)"
        rows += [(config, str(s), f"{pattern.format(s)}/evaluations.csv") for s in (0, 1, 2)
                 if (RESULTS / pattern.format(s) / "evaluations.csv").is_file()]
    return rows


RFCL_COUNTING = "--demo-start-sampler geometric --demo-start-count frontier --demo-start-window 3 --demo-start-min-success 1"
"""RFCL's draws and counting of the demo-start curriculum, as the runs that try them gave them."""

RFCL_START_RULES = RFCL_COUNTING + " --demo-start-time-limit 0.5"
"""RFCL's reverse-curriculum rules with its dynamic time limit (docs/design.md, "Episodes from later demo states")."""

HAND_HEIGHT_WEIGHT = {"peg-insert-side": "--feature-scale 1 1 2 1 2 2 1"}
"""Per task: the feature weights with the hand's height over the object weighed twice, as the runs
that try it gave them (docs/design.md, "Thresholds (Eq. 2)": choosing a weight)."""

CURRICULA_CONTROLS = {"pick-and-place": (("her", "pick_and_place_her_ds05fc08_s{}"),)}
"""Per task other than door-open: the baselines run on the recipe's curricula and demos (method, folders' pattern)."""


RECIPE = "--demo-starts 0.5 --forward-share 0.8 --floor-on advance"
"""The recipe's options as its runs gave them (the ``wayex`` preset's for WayEx since it took them over)."""

HEADLINE_BARS = {"door-open": 0.8, "pick-and-place": 0.6, "rs-lift": 0.6, "rs-door": 0.6, "assembly": 0.5,
                 "peg-insert-side": 0.5}
"""Each task's bar on the full distribution, from the issue that asked for one recipe (within 200k
steps on door-open, pick-and-place, rs-lift and rs-door; assembly and peg-insert-side: steps to 50 %)."""

HEADLINE_BUDGETS = {"assembly": 400_000, "peg-insert-side": 400_000}
"""The tasks whose bar the issue gives a budget other than 200k (steps to 50 %, aim: within 400k)."""

HEADLINE_BUDGET = 200_000
"""Every other task's budget for its bar."""


def headline_budget(task: str) -> int:
    """The env steps a task's recipe runs have to reach its bar in (:data:`HEADLINE_BUDGETS`, else 200k).

    :param task: a key of :data:`HEADLINE_BARS`.
    """
    return HEADLINE_BUDGETS.get(task, HEADLINE_BUDGET)

HEADLINE_CONTROLS = {"door-open": (("SAC (S) + the curricula", "door_open_sac_sparse_ds05fc08_s{}"),
                                   ("SAC + MCAC (the demo's actions) + the curricula", "door_open_sac_mcac_ds05fc08_s{}"),
                                   ("AWAC (the demo's actions) + the curricula", "door_open_awac_ds05fc08_s{}")),
                     "rs-door": (("SAC (S) + the curricula", "rs_door_sac_sparse_ds05fc08_s{}"),),
                     "pick-and-place": (("HER + the curricula", "pick_and_place_her_ds05fc08_s{}"),)}
"""Per task: the controls on the same demos and curricula, each with its folders' pattern."""

HEADLINE_HEADER = ["task", "bar, full distribution", "seeds run", "seeds at the bar within the budget (200k; 400k on assembly and peg-insert-side)", "steps to the bar, full distribution",
                   "steps to 80 % at the demo", "final full distribution", "wall-clock to the bar, min", "control: final / best, full distribution",
                   "files"]


def options_folder(task: str) -> str:
    """The folders' pattern of a task's runs with the recipe's options and the task's own settings
    (``{}``: the seed): ``_advance`` where ``wayex train TASK`` pays the floor on advances only (the
    recipe's), none where the task's own settings keep it on every transition (door-open); then
    ``_retarget`` where they retarget the demo (pick-and-place)."""
    from wayex.training import resolve_config

    config = resolve_config(task=task)
    floor = "_advance" if config.target.floor_on == "advance" else ""
    retarget = "_retarget" if config.reward.retarget else ""
    return task.replace("-", "_") + f"_ds05fc08{floor}{retarget}_s{{}}"


DROPPED_TASK_SETTINGS = {"rs-lift": "rs_lift_ds05fc08_advance_notask_s{}"}
"""Per task whose own settings the recipe made unnecessary: the folders' pattern of its runs
without them (``--no-task-defaults``), which is what ``wayex train TASK`` runs now."""


def recipe_folder(task: str) -> str:
    """The folders' pattern of a task's recipe runs, what ``wayex train TASK`` runs today
    (``{}``: the seed): :data:`DROPPED_TASK_SETTINGS`' where the task's settings were dropped, else
    :func:`options_folder`'s."""
    return DROPPED_TASK_SETTINGS.get(task, options_folder(task))


def first_row(rows: list[dict], column: str, level: float) -> dict | None:
    """The first evaluation row whose ``column`` is at least ``level``, else None.

    :param rows: ``evaluations.csv`` rows, in step order (:func:`read_evaluations`).
    :param column: a success column (``success_full``, ``success_demo``).
    :param level: the success it must reach.
    """
    return next((row for row in rows if row[column] >= level), None)


def steps_to(rows: list[dict], hit: dict | None) -> str:
    """The steps of ``hit`` (a row of ``rows``, :func:`first_row`'s), else ``not in`` the steps ``rows`` span."""
    return k(hit["timesteps"]) if hit else f"not in {k(rows[-1]['timesteps'])}"


def _step_reached(rows: list[dict], column: str, level: float) -> str:
    hit = first_row(rows, column, level)
    return k(hit["timesteps"]) if hit else "not reached"


def _per_seed(cells: list[str]) -> str:
    return " / ".join(cells)


def headline_row(task: str) -> list[str]:
    """One task's row of the headline table, from its recipe runs' ``evaluations.csv`` (seeds 0-2;
    the per-seed cells in the order of the seeds run).

    :param task: a key of :data:`HEADLINE_BARS`.
    """
    bar = HEADLINE_BARS[task]
    folders = [recipe_folder(task).format(s) for s in (0, 1, 2)]
    folders = [f for f in folders if (RESULTS / f / "evaluations.csv").is_file()]
    controls = []
    for control_name, control_pattern in HEADLINE_CONTROLS.get(task, ()):
        runs = [(s, read_evaluations(RESULTS / control_pattern.format(s) / "evaluations.csv")) for s in (0, 1, 2)
                if (RESULTS / control_pattern.format(s) / "evaluations.csv").is_file()]
        if runs:
            controls.append(control_name + ": " + ", ".join(
                f"seed {s} {r[-1]['success_full']:.2f} / {max(x['success_full'] for x in r):.2f} ({k(r[-1]['timesteps'])})"
                for s, r in runs))
    control = "; ".join(controls) or "not measured"
    if not folders:
        return [task, f"{bar:.1f}", "none yet with the recipe", "-", "-", "-", "-", "-", control, "-"]
    to_bar, to_demo, final, wall, reached = [], [], [], [], 0
    seeds_run = ", ".join(f.rsplit("_s", 1)[1] for f in folders)
    for folder in folders:
        evaluations = [r for r in read_evaluations(RESULTS / folder / "evaluations.csv") if r["timesteps"] <= headline_budget(task)]
        hit = first_row(evaluations, "success_full", bar)
        demo = first_row(evaluations, "success_demo", 0.8)
        reached += hit is not None
        to_bar.append(steps_to(evaluations, hit))
        to_demo.append(steps_to(evaluations, demo))
        final.append(f"{evaluations[-1]['success_full']:.2f} ({k(evaluations[-1]['timesteps'])})")
        wall.append(minutes(hit["wall_time"]) if hit else "-")
    files = ", ".join(f"[{f}]({LINK_PREFIX}{f}/)" for f in folders)
    return [task, f"{bar:.1f}", seeds_run, f"{reached} of {len(folders)}", _per_seed(to_bar), _per_seed(to_demo), _per_seed(final), _per_seed(wall), control, files]


def headline_table() -> str:
    """One row per task: the recipe (`wayex train TASK`, its options given as :data:`RECIPE`, but
    for a task's own floor, :func:`recipe_folder`) against its bar, seed by seed."""
    lines = ["| " + " | ".join(HEADLINE_HEADER) + " |", "|" + "---|" * len(HEADLINE_HEADER)]
    lines += ["| " + " | ".join(headline_row(task)) + " |" for task in HEADLINE_BARS]
    return "\n".join(lines)


MC_BOUND_HEADER = ["task", "seed", "common span", "steps to the bar, full distribution: without / with",
                   "best full distribution: without / with", "mean full distribution over the span: without / with",
                   "steps to 80 % at the demo: without / with", "files"]


def mc_bound_pairs() -> list[tuple[str, int, str, str]]:
    """(task, seed, folder without, folder with) of every committed pair of a recipe run and the
    same run with ``--mc-bound`` (the same seed, demo and options otherwise)."""
    pairs = []
    for task in HEADLINE_BARS:
        without = options_folder(task)  # the bound was paired with the task's settings of its day
        with_bound = without.replace("_s{}", "_mc_s{}")
        pairs += [(task, s, without.format(s), with_bound.format(s)) for s in (0, 1, 2)
                  if all((RESULTS / f.format(s) / "evaluations.csv").is_file() for f in (without, with_bound))]
    return pairs


def mc_bound_table() -> str:
    """The recipe against the recipe with ``--mc-bound``, seed by seed, over the steps both runs
    of a pair evaluated (the first evaluation at or past the bar, the best, the mean; the bar is
    :data:`HEADLINE_BARS`' of the task)."""
    lines = ["| " + " | ".join(MC_BOUND_HEADER) + " |", "|" + "---|" * len(MC_BOUND_HEADER)]
    for task, seed, without, with_bound in mc_bound_pairs():
        runs = [read_evaluations(RESULTS / f / "evaluations.csv") for f in (without, with_bound)]
        span = min(r[-1]["timesteps"] for r in runs)
        runs = [[row for row in r if row["timesteps"] <= span] for r in runs]
        full = [[row["success_full"] for row in r] for r in runs]
        lines.append("| " + " | ".join([
            task, str(seed), f"0-{k(span)}", " / ".join(_step_reached(r, "success_full", HEADLINE_BARS[task]) for r in runs),
            " / ".join(f"{max(f):.2f}" for f in full), " / ".join(f"{sum(f) / len(f):.2f}" for f in full),
            " / ".join(_step_reached(r, "success_demo", 0.8) for r in runs),
            ", ".join(f"[{f}]({LINK_PREFIX}{f}/)" for f in (without, with_bound)),
        ]) + " |")
    return "\n".join(lines)


BASE_HEADER = ["task (bar)", "seed", "base", "steps run", "steps to the bar, full distribution", "wall-clock to it, min",
               "steps to 80 % at the demo", "wall-clock to it, min", "best full distribution", "env steps/s over the run",
               "files"]


def base_folders(task: str) -> tuple[tuple[str, str], tuple[str, str]]:
    """The folders' patterns (``{}``: the seed) of a task's WayEx runs on SAC, the recipe's
    (:func:`recipe_folder`), and on CrossQ, the same options with ``--algo crossq``
    (``<task>_crossq_ds05fc08...``), each with its base's name."""
    return ("SAC", recipe_folder(task)), ("CrossQ", options_folder(task).replace("_ds05fc08", "_crossq_ds05fc08", 1))


def base_table() -> str:
    """WayEx on SAC against WayEx on CrossQ (``--algo crossq``, a 256-wide critic), the same seeds,
    demos and recipe: env steps and wall-clock minutes to the task's bar (:data:`HEADLINE_BARS`) on
    the full distribution and to 80 % at the demo, for every task and seed whose CrossQ run is
    committed."""
    lines = ["| " + " | ".join(BASE_HEADER) + " |", "|" + "---|" * len(BASE_HEADER)]
    for task, bar in HEADLINE_BARS.items():
        sac, crossq = base_folders(task)
        for seed in (0, 1, 2):
            if not (RESULTS / crossq[1].format(seed) / "evaluations.csv").is_file():
                continue
            for base, pattern in (sac, crossq):
                folder = pattern.format(seed)
                rows = read_evaluations(RESULTS / folder / "evaluations.csv")
                cells = []
                for column, level in (("success_full", bar), ("success_demo", 0.8)):
                    hit = first_row(rows, column, level)
                    cells += [steps_to(rows, hit), minutes(hit["wall_time"]) if hit else "-"]
                lines.append("| " + " | ".join([
                    f"{task} ({bar:.1f})", str(seed), base, k(rows[-1]["timesteps"]), *cells,
                    f"{max(r['success_full'] for r in rows):.2f}", f"{rows[-1]['timesteps'] / rows[-1]['wall_time']:.0f}",
                    f"[{folder}]({LINK_PREFIX}{folder}/)",
                ]) + " |")
    return "\n".join(lines)


BRANCH_HEADER = ["seed", "from", "changed", "to", "full distribution: mean / min / last", "evaluations >= 0.8 full",
                 "at the demo: mean / last", "furthest box entered at the demo: mean", "files"]


def branch_table(source: str, branches: list[str]) -> str:
    """Branches of one checkpoint (``wayex train --resume RUN --branch NEW``), each with the
    ``branch.json`` that names its step and changes, against the uninterrupted run over the same
    steps (the first row, where it is committed). Only the evaluations after the branch's step
    count, up to the last step every branch reached.

    :param source: the uninterrupted run's folder under docs/results/.
    :param branches: the branches' folders under docs/results/ (each from that run's seed and config).
    """
    lines = ["| " + " | ".join(BRANCH_HEADER) + " |", "|" + "---|" * len(BRANCH_HEADER)]
    first = json.loads((RESULTS / branches[0] / "branch.json").read_text())["from_step"]
    last = min(read_evaluations(RESULTS / b / "evaluations.csv")[-1]["timesteps"] for b in branches)  # the span all share
    seed = re.search(r"_s(\d+)", source).group(1)
    runs = [source, *branches] if (RESULTS / source / "evaluations.csv").is_file() else branches
    for folder in runs:
        meta = json.loads((RESULTS / folder / "branch.json").read_text()) if folder != source else None
        start = meta["from_step"] if meta else first
        rows = [r for r in read_evaluations(RESULTS / folder / "evaluations.csv") if start < r["timesteps"] <= last]
        full, demo = [r["success_full"] for r in rows], [r["success_demo"] for r in rows]
        if meta is None:
            changed = "none: the run itself, not interrupted"
        else:
            changed = ", ".join(f"{name} {old} -> {new}" for name, (old, new) in meta["changed"].items()) or \
                "none (a new episode at the branch, then its own draws)"
        lines.append("| " + " | ".join([
            seed, k(start), changed, k(rows[-1]["timesteps"]),
            f"{sum(full) / len(full):.2f} / {min(full):.2f} / {full[-1]:.2f}", f"{sum(x >= 0.8 for x in full)} of {len(full)}",
            f"{sum(demo) / len(demo):.2f} / {demo[-1]:.1f}",
            f"{sum(r['eval_best_waypoint'] for r in rows) / len(rows):.0f}", f"[{folder}]({LINK_PREFIX}{folder}/)",
        ]) + " |")
    return "\n".join(lines)


BRANCH_VARIANTS = ("control", "tau005", "lr1e-4", "nofar")


def door_open_branches(forks: tuple[tuple[int, str], ...] = ((1, "90k"), (2, "70k"))) -> str:
    """The branches of door-open's collapsing seeds (``--demo-starts 0.5 --forward-share 0.8``,
    ``benchmarks/door_open_branches.py``), each against the uninterrupted run.

    :param forks: (seed, fork step) of each checkpoint: seed 1's at 90k and seed 2's at 70k are committed.
    """
    tables = []
    for seed, step in forks:
        found = [f"door_open_ds05fc08_s{seed}_from{step}_{v}" for v in BRANCH_VARIANTS]
        found = [f for f in found if (RESULTS / f / "branch.json").is_file()]
        if found:
            tables.append(branch_table(f"door_open_ds05fc08_s{seed}", found))
    header, rule = tables[0].splitlines()[:2]
    return "\n".join([header, rule, *(line for t in tables for line in t.splitlines()[2:])])


def blocks() -> dict[str, str]:
    """Every table and computed note, by name, in page order."""
    return {
        "headline": headline_table(),
        "full-distribution": full_distribution_table(full_distribution_runs()),
        "mc-bound": mc_bound_table(),
        "bases": base_table(),
        "door-open-branches": door_open_branches(),
        "door-open": table(door_open()),
        "door-open-controls": control_table(door_open_controls()),
        "peg-insert-side": table(peg_insert_side()),
        "peg-insert-side-diagnostics": peg_diagnostics_note(),
        "peg-insert-side-full-distribution": full_distribution_table(curricula_runs("peg-insert-side")),
        "assembly": table(assembly()),
        "assembly-full-distribution": full_distribution_table(curricula_runs("assembly")),
        "pick-and-place": table(pick_and_place()),
        "pick-and-place-full-distribution": full_distribution_table(curricula_runs("pick-and-place")),
        "rs-door": table(rs_door()),
        "rs-door-full-distribution": full_distribution_table(curricula_runs("rs-door")),
        "rs-lift": table(rs_lift()),
        "rs-lift-full-distribution": full_distribution_table(curricula_runs("rs-lift")),
    }


def page_blocks(text: str) -> dict[str, str]:
    """The blocks of a page: after each marker line, up to the next blank line."""
    found = {}
    lines = text.splitlines()
    for i, line in enumerate(lines):
        m = re.fullmatch(r"<!-- results_tables: (\S+) -->", line.strip())
        if m:
            body = []
            for line2 in lines[i + 1:]:
                if not line2.strip():
                    break
                body.append(line2)
            found[m.group(1)] = "\n".join(body)
    return found


def update_page(text: str, computed: dict[str, str]) -> str:
    """The page with every marker's block replaced by its computed body (the prose is untouched).

    :param text: the page's Markdown.
    :param computed: the blocks by name, from :func:`blocks`.
    :return: the new page; a marker whose name is not computed raises ``KeyError``.
    """
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        out.append(line)
        i += 1
        m = re.fullmatch(r"<!-- results_tables: (\S+) -->", line.strip())
        if not m:
            continue
        if m.group(1) not in computed:
            raise KeyError(f"the page has a block {m.group(1)!r} that results_tables.py does not compute")
        while i < len(lines) and lines[i].strip():
            i += 1
        out.extend(computed[m.group(1)].splitlines())
    return "\n".join(out) + ("\n" if text.endswith("\n") else "")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", metavar="PAGE", help="compare the page's tables with the computed ones; exit 1 if any differs")
    parser.add_argument("--update", metavar="PAGE", help="rewrite the page's tables from the committed files, leaving its prose as it is")
    args = parser.parse_args(argv)
    computed = blocks()
    if args.update:
        page_path = Path(args.update)
        new_text = update_page(page_path.read_text(), computed)
        temporary = page_path.with_name(f".{page_path.name}.tmp")
        temporary.write_text(new_text)
        temporary.replace(page_path)
        print(f"{args.update}: {len(page_blocks(new_text))} blocks written")
        return 0
    if args.check:
        page = page_blocks(Path(args.check).read_text())
        bad = [name for name in computed if page.get(name) != computed[name]]
        bad += [name for name in page if name not in computed]
        for name in bad:
            print(f"{args.check}: block {name!r} {'is missing' if name not in page else 'differs'}", file=sys.stderr)
        if not bad:
            print(f"{args.check}: all {len(computed)} blocks agree with the committed files")
        return 1 if bad else 0
    for name, body in computed.items():
        print(MARKER.format(name))
        print(body)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""One task, one demonstration per seed: WayEx against the paper's baselines, same seeds and budget.

The machinery behind ``benchmarks/door_open.py`` and ``benchmarks/pick_and_place.py`` (each is
this module with its task's defaults). One demo per seed is recorded with the task's scripted
expert from placement seed = run seed; the baselines that read demo transitions get that same
demo. Every cell trains with the task's own settings (``wayex tasks``) under its variant's options;
a variant without ``--demo-starts`` gets ``--demo-starts 0``, so that it means the same on every
task. Each cell is a normal ``wayex train`` run folder under ``--root``; cells that already
finished are not re-run, so a benchmark can be stopped and started again. Writes ``<name>.json``
(per-run success curves, steps to 80 % success at the demo's start/goal) and ``<name>.png`` into
``--out``, both atomically. For grids over several tasks with mean/std bands, use ``wayex sweep``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

VARIANTS = {
    "wayex-bound": ["--method", "wayex", "--target", "bound"],
    "wayex-paper": ["--method", "wayex", "--target", "paper"],
    "wayex-reward": ["--method", "wayex", "--target", "reward"],
    # the critic sees the waypoint score; boxes widen towards the next waypoint only, from a 2 cm floor;
    # Eq. 3's far value (the ablation of the slope below, which is the default now)
    "wayex-observe-next": ["--method", "wayex", "--target", "bound", "--observe-waypoints", "--threshold-steps", "next",
                           "--initial-threshold", "0.02", "--near-value-slope", "0"],
    # as above, and a state just outside its nearest box scores r(t) - 5 per box-width instead of the far value
    "wayex-observe-slope": ["--method", "wayex", "--target", "bound", "--observe-waypoints", "--threshold-steps", "next",
                            "--initial-threshold", "0.02", "--near-value-slope", "5"],
    # half the training episodes start from a later demo state, moved back as the agent learns to finish
    # (a backward curriculum; Meta-World tasks, not in the paper): with the waypoint reward, and without it
    "wayex-demo-starts": ["--method", "wayex", "--target", "bound", "--demo-starts", "0.5"],
    "sac-sparse-demo-starts": ["--method", "sac-sparse", "--demo-starts", "0.5"],
    "sac-sparse": ["--method", "sac-sparse"],
    "sac-dense": ["--method", "sac-dense"],
    "her": ["--method", "her"],
    "sac-rb": ["--method", "sac-rb"],
    "sac-mcac": ["--method", "sac-mcac"],
    "awac": ["--method", "awac"],
    "awac-mcac": ["--method", "awac-mcac"],
}


def cell_dir(root: Path, task: str, variant: str, seed: int) -> Path:
    """The run folder of one (variant, seed) cell.

    :param root: the benchmark's folder of run folders.
    :param task: the task id.
    :param variant: a key of :data:`VARIANTS`.
    :param seed: the run's seed.
    """
    return root / f"{task}__{variant}__s{seed}"


def run_cell(root: Path, task: str, variant: str, seed: int, steps: int, extra: list[str]) -> tuple[str, int, int]:
    """Train one cell in a subprocess (one torch thread) unless it already finished.

    :param root: the benchmark's folder of run folders.
    :param task: the task id.
    :param variant: a key of :data:`VARIANTS`.
    :param seed: the run's seed (also the demo's placement seed).
    :param steps: env steps to train for.
    :param extra: more ``wayex train`` options.
    :return: variant, seed and the exit code (0 for a cell finished before).
    """
    out = cell_dir(root, task, variant, seed)
    if (out / "summary.json").is_file():
        return variant, seed, 0
    if out.exists():  # an interrupted cell: start it again from scratch
        shutil.rmtree(out)
    options = VARIANTS[variant]
    if "--demo-starts" not in options:  # a variant without the curriculum is without it on every task (assembly's own is 0.5)
        options = [*options, "--demo-starts", "0"]
    cmd = [sys.executable, "-m", "wayex", "train", task, "--seed", str(seed), "--steps", str(steps),
           "--out", str(out), "--torch-threads", "1", "--no-progress", *options, *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    with open(root / f"{out.name}.log", "w") as handle:
        code = subprocess.call(cmd, stdout=handle, stderr=subprocess.STDOUT, env=env)
    return variant, seed, code


def collect(root: Path, task: str, variants: list[str], seeds: list[int]) -> dict[str, Any]:
    """The success curves of every cell that has evaluations.

    :param root: the benchmark's folder of run folders.
    :param task: the task id.
    :param variants: which variants to read.
    :param seeds: which seeds to read.
    """
    from wayex.training.plots import read_evaluations
    from wayex.training.run import steps_to_success

    results: dict[str, Any] = {"task": task, "runs": []}
    for variant in variants:
        for seed in seeds:
            folder = cell_dir(root, task, variant, seed)
            csv_path = folder / "evaluations.csv"
            if not csv_path.is_file():
                continue
            rows = read_evaluations(csv_path)
            results["runs"].append({
                "variant": variant,
                "seed": seed,
                "finished": (folder / "summary.json").is_file(),
                "timesteps": [int(r["timesteps"]) for r in rows],
                "success_demo": [r["success_demo"] for r in rows],
                "success_sigma": [r["success_sigma"] for r in rows],
                "sigma": [r["sigma"] for r in rows],
                "best_waypoint": [int(r["best_waypoint"]) for r in rows],
                "eval_mean_best_waypoint": [r.get("eval_mean_best_waypoint") for r in rows],
                "steps_to_80pct_demo": steps_to_success(rows, 0.8),
                "final_success_demo": rows[-1]["success_demo"],
                "wall_time_s": rows[-1]["wall_time"],
            })
    return results


def plot(results: dict[str, Any], out_png: Path) -> None:
    """Success at the demo's start/goal, and WayEx's highest demo waypoint reached, per run.

    :param results: what :func:`collect` returned, with ``steps``.
    :param out_png: where to write the figure (atomically).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wayex.io import atomic_path

    palette = plt.get_cmap("tab10")
    colors = {name: palette(i) for i, name in enumerate(VARIANTS)}
    fig, (ax, progress) = plt.subplots(1, 2, figsize=(12, 4.2))
    seen = set()
    for run in results["runs"]:
        label = run["variant"] if run["variant"] not in seen else None
        seen.add(run["variant"])
        style = dict(color=colors.get(run["variant"]), alpha=0.85, linestyle=["-", "--", ":"][run["seed"] % 3])
        ax.plot(run["timesteps"], run["success_demo"], label=label, **style)
        if run["variant"].startswith("wayex"):
            progress.plot(run["timesteps"], run["best_waypoint"], label=f"{run['variant']} seed {run['seed']}", **style)
    ax.axhline(0.8, color="k", linewidth=0.6, linestyle=":")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("success rate at the demo's start/goal")
    ax.set_title(f"{results['task']}, one demonstration, {results['steps']} steps (line style = seed)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    if seen:
        ax.legend()
    progress.set_xlabel("environment steps")
    progress.set_ylabel("highest demo waypoint reached (proximal)")
    progress.set_title("progress along the demonstration")
    progress.grid(alpha=0.3)
    if progress.get_legend_handles_labels()[0]:
        progress.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(out_png, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def main(*, task: str, default_steps: int, default_variants: list[str], default_name: str, description: str) -> None:
    """Parse the command line and run the benchmark of one task.

    :param task: the task id.
    :param default_steps: ``--steps`` when not given.
    :param default_variants: ``--variants`` when not given.
    :param default_name: ``--name`` when not given (stem of the outputs and of the default root).
    :param description: the calling script's docstring, for ``--help``.
    """
    from wayex.io import write_json_atomic

    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=default_steps)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--variants", nargs="+", default=default_variants, choices=list(VARIANTS))
    parser.add_argument("--name", default=default_name, help="stem of the output files (and of the default --root)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--root", type=Path, default=None, help="where the cells' run folders go (default: runs/benchmark_<name>)")
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    parser.add_argument("--collect-only", action="store_true", help="only aggregate the cells already run")
    parser.add_argument("extra", nargs="*", help="extra `wayex train` options for every cell (after --)")
    args = parser.parse_args()
    args.root = args.root or Path("runs") / f"benchmark_{args.name}"
    args.root.mkdir(parents=True, exist_ok=True)
    failed = 0
    if not args.collect_only:
        cells = [(v, s) for s in args.seeds for v in args.variants]
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            for variant, seed, code in pool.map(lambda c: run_cell(args.root, task, c[0], c[1], args.steps, args.extra), cells):
                failed += code != 0
                print(f"{variant} seed {seed}: {'ok' if code == 0 else f'exit {code}, see its .log in {args.root}'}", flush=True)
    results = collect(args.root, task, args.variants, args.seeds)
    results["steps"] = args.steps
    write_json_atomic(args.out / f"{args.name}.json", results)
    plot(results, args.out / f"{args.name}.png")
    for run in results["runs"]:
        print(f"{run['variant']:12s} seed {run['seed']}: final success {run['final_success_demo']:.2f}, "
              f"steps to 80% {run['steps_to_80pct_demo']}, best waypoint {max(run['best_waypoint'])}")
    if failed:
        sys.exit(1)

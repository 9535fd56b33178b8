"""Benchmark on Meta-World door-open: WayEx (each target reading) against the paper's baselines.

Same seeds, same budget, one demo per seed (recorded with the scripted policy from placement seed
= run seed; the baselines that read demo transitions get that same demo). Each cell is a normal
``wayex train`` run folder under ``--root``; cells that already finished are not re-run, so the
script can be stopped and started again. Writes ``<name>.json`` (per-run success curves, steps to
80 % success at the demo's start/goal) and ``<name>.png`` into ``--out``.

    python benchmarks/door_open.py --steps 60000 --seeds 0 1 2 --workers 2          # issue 2: readings vs SAC (S)
    python benchmarks/door_open.py --name door_open_baselines --steps 20000 --seeds 0 \
        --variants wayex-reward sac-sparse sac-dense her sac-rb sac-mcac awac awac-mcac   # every method

Runs take ~30 env-steps/s each with two in parallel on a 2-core CPU (one torch thread each).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

VARIANTS = {
    "wayex-bound": ["--method", "wayex", "--target", "bound"],
    "wayex-paper": ["--method", "wayex", "--target", "paper"],
    "wayex-reward": ["--method", "wayex", "--target", "reward"],
    "sac-sparse": ["--method", "sac-sparse"],
    "sac-dense": ["--method", "sac-dense"],
    "her": ["--method", "her"],
    "sac-rb": ["--method", "sac-rb"],
    "sac-mcac": ["--method", "sac-mcac"],
    "awac": ["--method", "awac"],
    "awac-mcac": ["--method", "awac-mcac"],
}
DEFAULT_VARIANTS = ["wayex-bound", "wayex-paper", "sac-sparse"]


def cell_dir(root: Path, variant: str, seed: int) -> Path:
    return root / f"door-open__{variant}__s{seed}"


def run_cell(root: Path, variant: str, seed: int, steps: int, extra: list[str]) -> tuple[str, int, int]:
    out = cell_dir(root, variant, seed)
    if (out / "summary.json").is_file():
        return variant, seed, 0
    if out.exists():  # an interrupted cell: start it again from scratch
        import shutil

        shutil.rmtree(out)
    log = root / f"{out.name}.log"
    cmd = [sys.executable, "-m", "wayex", "train", "door-open", "--seed", str(seed), "--steps", str(steps),
           "--out", str(out), "--torch-threads", "1", "--no-progress", *VARIANTS[variant], *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    with open(log, "w") as handle:
        code = subprocess.call(cmd, stdout=handle, stderr=subprocess.STDOUT, env=env)
    return variant, seed, code


def collect(root: Path, variants: list[str], seeds: list[int]) -> dict:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    from wayex.training.plots import read_evaluations
    from wayex.training.run import steps_to_success

    results: dict = {"runs": []}
    for variant in variants:
        for seed in seeds:
            folder = cell_dir(root, variant, seed)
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
                "best_waypoint": [int(r["best_waypoint"]) for r in rows],
                "steps_to_80pct_demo": steps_to_success(rows, 0.8),
                "final_success_demo": rows[-1]["success_demo"],
                "wall_time_s": rows[-1]["wall_time"],
            })
    return results


def plot(results: dict, out_png: Path) -> None:
    """Success at the demo's start/goal and the highest demo waypoint reached, per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    ax.set_title(f"door-open, one demonstration, {results['steps']} steps (line style = seed)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend()
    progress.set_xlabel("environment steps")
    progress.set_ylabel("highest demo waypoint reached (proximal)")
    progress.set_title("progress along the demonstration (77-101 waypoints)")
    progress.grid(alpha=0.3)
    progress.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=60_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--variants", nargs="+", default=DEFAULT_VARIANTS, choices=list(VARIANTS))
    parser.add_argument("--name", default="door_open", help="stem of the output files (and of the default --root)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--root", type=Path, default=None, help="where the cells' run folders go (default: runs/benchmark_<name>)")
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    parser.add_argument("--collect-only", action="store_true", help="only aggregate the cells already run")
    parser.add_argument("extra", nargs="*", help="extra `wayex train` options for every cell (after --)")
    args = parser.parse_args()
    args.root = args.root or Path("runs") / f"benchmark_{args.name}"
    args.root.mkdir(parents=True, exist_ok=True)
    if not args.collect_only:
        cells = [(v, s) for s in args.seeds for v in args.variants]
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            for variant, seed, code in pool.map(lambda c: run_cell(args.root, c[0], c[1], args.steps, args.extra), cells):
                print(f"{variant} seed {seed}: {'ok' if code == 0 else f'exit {code}'}", flush=True)
    results = collect(args.root, args.variants, args.seeds)
    results["steps"] = args.steps
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{args.name}.json").write_text(json.dumps(results, indent=2) + "\n")
    plot(results, args.out / f"{args.name}.png")
    for run in results["runs"]:
        print(f"{run['variant']:12s} seed {run['seed']}: final success {run['final_success_demo']:.2f}, "
              f"steps to 80% {run['steps_to_80pct_demo']}, best waypoint {max(run['best_waypoint'])}")


if __name__ == "__main__":
    main()

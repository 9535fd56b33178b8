"""The ``wayex`` command line: parses, calls the library, prints. Nothing else lives here."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from wayex.config_cli import add_setting_options, given_settings
from wayex.errors import ConfigError, WayexError


def _cmd_demo_record(args: argparse.Namespace) -> int:
    from wayex.demo import check_demo_destination, save_demos
    from wayex.experts import record_demos

    check_demo_destination(args.out)  # before the recording, which takes seconds to minutes
    demos = record_demos(args.task, episodes=args.episodes, seed=args.seed)
    save_demos(args.out, demos)
    lengths = [d.num_states for d in demos]
    print(f"recorded {len(demos)} demonstration(s) of {args.task} into {args.out} (states per demo: {lengths})")
    return 0


def _cmd_demo_info(args: argparse.Namespace) -> int:
    from wayex.demo import load_demos

    demos = load_demos(args.path)
    first = demos[0]
    print(f"file:        {args.path}")
    print(f"task:        {first.task_id}")
    print(f"demos:       {len(demos)}")
    print(f"features:    {first.num_features}")
    for i, name in enumerate(first.feature_names):
        column = first.states[:, i]
        print(f"  [{i}] {name:24s} start {column[0]: .4f}  goal {column[-1]: .4f}")
    for i, demo in enumerate(demos):
        actions = "with actions" if demo.actions is not None else "states only"
        if demo.simulator_states is not None:
            actions += " and simulator states (--demo-starts)"
        placement = "none" if demo.placement is None else " ".join(f"{x:.4f}" for x in demo.placement)
        print(f"demo {i}: {demo.num_states} states, seed {demo.seed}, success {demo.success}, {actions}, "
              f"source {demo.source}, placement [{placement}]")
    return 0


def _cmd_demo_import(args: argparse.Namespace) -> int:
    from wayex.datasets import import_minari
    from wayex.demo import check_demo_destination, save_demos

    check_demo_destination(args.out)
    demos = import_minari(args.dataset_id, task=args.task, episodes=args.episodes, successful_only=not args.include_failed)
    save_demos(args.out, demos)
    lengths = [d.num_states for d in demos]
    print(f"imported {len(demos)} demonstration(s) of {demos[0].task_id} from Minari dataset {args.dataset_id} "
          f"into {args.out} (states per demo: {lengths})")
    return 0


def _cmd_demo_export(args: argparse.Namespace) -> int:
    from wayex.datasets import export_minari
    from wayex.demo import load_demos

    demos = load_demos(args.path)
    path = export_minari(demos, args.dataset_id, author=args.author, description=args.description)
    print(f"exported {len(demos)} demonstration(s) of {demos[0].task_id} into Minari dataset {args.dataset_id} at {path}")
    return 0


RESUME_KEEPS = frozenset({"progress", "steps", "keep_checkpoint"})
"""The only ``wayex train`` options that may change on ``--resume`` (``--steps N`` trains the run on
to N steps): the rest come from the run's config.yaml."""


def _cmd_train(args: argparse.Namespace) -> int:
    from wayex.training import restart_run, resume_run, train

    if args.resume is None:
        if args.restart:
            raise WayexError("--restart begins a run folder's run again: give it with --resume RUN_DIR")
        if args.branch is not None:
            raise WayexError("--branch NEW_DIR trains on from another run's checkpoint: give that run with --resume RUN_DIR")
        if args.task is None:
            raise WayexError("wayex train needs a task id (see `wayex tasks`), or --resume RUN_DIR to continue a run")
        from wayex.training.settings import describe_settings, resolve_settings

        resolution = resolve_settings(**given_settings(args))
        if args.help_config:
            print(describe_settings(resolution))
            return 0
        result = train(resolution.config)
    else:
        from wayex.training.run import read_config

        saved = read_config(args.resume)
        if args.task is not None and args.task != saved.task:
            raise WayexError(f"--resume {args.resume}: that run trains {saved.task!r}, not {args.task!r}")
        if args.branch is not None:
            return _branch(args)
        given = [name for name in given_settings(args) if name not in RESUME_KEEPS and name != "task"]
        if given:
            options = ", ".join("--" + name.replace("_", "-") for name in given)
            raise WayexError(f"--resume continues a run with the settings of its config.yaml; drop {options}")
        # None (the option not given): as the run was started
        options = {name: getattr(args, name, None) for name in RESUME_KEEPS}
        if args.restart:
            result = restart_run(args.resume, **options)
            print(f"started over from step 0; the earlier files are in {result.previous_dir}")
        else:
            result = resume_run(args.resume, **options)
        if result.already_finished:
            print("the run had already finished: nothing to resume")
        elif result.resumed_from_step is not None:
            print(f"resumed from the checkpoint at step {result.resumed_from_step}")
    _print_result(result)
    return 0


def _branch(args: argparse.Namespace) -> int:
    from wayex.training.branch import branch_run

    if args.restart:
        raise WayexError("--branch trains on from RUN_DIR's checkpoint; --restart begins a run again: give one of them")
    changes = {name: value for name, value in given_settings(args).items() if name not in RESUME_KEEPS and name != "task"}
    options = {name: getattr(args, name, None) for name in RESUME_KEEPS}
    result = branch_run(args.resume, args.branch, changes=changes, **options)
    print(f"branched from {args.resume} at step {result.resumed_from_step}")
    _print_result(result)
    return 0


def _print_result(result: Any) -> None:
    last = result.evaluations[-1]
    print(f"run folder: {result.run_dir}")
    full = last.get("success_full")  # None (a fresh row) or NaN (read back) without full-distribution evaluations
    if full is not None and math.isfinite(full):
        print(f"final success on the full start/goal distribution: {full:.2f}")
    print(f"final success at the demo's start/goal: {last['success_demo']:.2f} (at sigma {last['sigma']:.3f}: {last['success_sigma']:.2f})")


def _cmd_eval(args: argparse.Namespace) -> int:
    from wayex.evaluate import evaluate_run, map_run, profile_run

    if args.map and args.demo_states:
        raise ConfigError("--map and --demo-states are two different evaluations: give one of them")
    if args.demo_states:
        found = profile_run(args.run_dir, stride=args.demo_states_stride, episodes=args.demo_states_episodes,
                            seed=args.seed, deterministic=args.deterministic, best=args.best)
        solved = found["earliest_solved"]
        curriculum = found["curriculum_start"]
        print(f"success from the demo's states (0..{found['num_states'] - 1}): mean {found['mean_success']:.2f}; "
              + (f"solved from state {solved} on" if solved is not None else "not solved from its last start state")
              + (f"; the curriculum's last start: state {curriculum}" if curriculum is not None else ""))
        print(f"written: {found['csv']}, {found['png']}")
        return 0
    if args.map:
        found = map_run(args.run_dir, grid=args.map_grid, episodes=args.map_episodes, seed=args.seed,
                        deterministic=args.deterministic, best=args.best)
        print(f"success over {found['names'][0]} x {found['names'][1]}: mean {found['mean_success']:.2f}")
        print(f"written: {found['csv']}, {found['png']}")
        return 0
    report = evaluate_run(args.run_dir, episodes=args.episodes, seed=args.seed, deterministic=args.deterministic,
                          best=args.best)
    for name, result in report["placements"].items():
        print(f"{name:24s} success {result['success_rate']:.2f}  mean return {result['mean_return']:.1f}  "
              f"waypoint reached: best {result['best_waypoint']}, mean {result['mean_best_waypoint']:.1f}  "
              f"({result['episodes']} episodes)")
    print(f"written: {report['path']}")
    return 0


def _cmd_gridworld(args: argparse.Namespace) -> int:
    from wayex.tasks.gridworld import run_gridworld

    text = run_gridworld(size=args.size, seed=args.seed, out=args.out)
    print(text)
    return 0


def _as_option(name: str, value: Any) -> str:
    """How a ``wayex train`` command line gives a setting.

    >>> _as_option("fast_update", True), _as_option("expansion", False), _as_option("inside_progress", 1.0)
    ('--fast-update', '--no-expansion', '--inside-progress 1')
    """
    flag = name.replace("_", "-")
    if isinstance(value, bool):
        return f"--{flag}" if value else f"--no-{flag}"
    return f"--{flag} {format(value, 'g') if isinstance(value, float) else value}"


def _cmd_tasks(args: argparse.Namespace) -> int:
    from wayex.experts.recording import EXPERT_FAILED_BELOW, load_expert_success
    from wayex.tasks import get_task, task_ids

    measured = load_expert_success()

    def expert_line(task_id: str) -> str:
        record = measured.get(task_id)
        if record is None:
            return "scripted demo success: not measured (run `python benchmarks/expert_success.py`)"
        if record.get("success_rate") is None:
            return f"scripted demo: FAILED, the expert raised ({record.get('error', 'no message')})"
        rate = float(record["success_rate"])
        failed = f" - FAILED (below {EXPERT_FAILED_BELOW:.2f})" if rate < EXPERT_FAILED_BELOW else ""
        return f"scripted demo success: {rate:.2f} over {record['episodes']} episodes (measured {record['measured']}){failed}"

    def show(task_id: str, description: str, family: str, episode_length: int, features: list[str], extra: dict) -> None:
        record = measured.get(task_id, {})
        sizes = [extra.get(key, record.get(key, "not measured")) for key in ("observation_size", "action_size")]
        print(f"{task_id}: {description}")
        print(f"  family {family}, observation {sizes[0]}, action {sizes[1]}, episode length {episode_length}")
        print(f"  {expert_line(task_id)}")
        print(f"  {len(features)} features: " + ", ".join(features))

    for task_id in task_ids():
        spec = get_task(task_id).spec
        show(task_id, spec.description, spec.family, spec.episode_length, list(spec.feature_names), spec.extra)
        if spec.train_defaults:
            options = " ".join(_as_option(name, value) for name, value in spec.train_defaults.items())
            print(f"  trains with {options} (the task's own under the wayex preset; an option given, or "
                  "--no-task-defaults, overrides them; the measurements behind them: docs/design.md, "
                  "\"A task's own train settings\")")
    if args.all:
        from wayex.tasks.metaworld import generic_description, generic_task_ids

        ids = generic_task_ids()
        print(f"\nMeta-World v3, {len(ids)} envs with a scripted policy (metaworld/<env-name>, features from the observation layout):")
        for task_id in ids:
            record = measured.get(task_id, {})
            if "feature_names" in record:  # measured: list it without building the env (0.2 s each)
                show(task_id, generic_description(task_id.split("/", 1)[1]), "metaworld", record["episode_length"],
                     record["feature_names"], record)
            else:
                spec = get_task(task_id).spec
                show(task_id, spec.description, spec.family, spec.episode_length, list(spec.feature_names), spec.extra)
    return 0


def _cmd_methods(args: argparse.Namespace) -> int:
    from wayex.methods import get_method, table_one

    rows = table_one()
    columns = ["method", "label", "requires action space", "requires pre-training", "expert demos", "reward"]
    widths = {c: max(len(c), *(len(row[c]) for row in rows)) for c in columns}
    print("  ".join(c.ljust(widths[c]) for c in columns))
    for row in rows:
        print("  ".join(row[c].ljust(widths[c]) for c in columns))
    print()
    for row in rows:
        print(f"{row['method']:11s} {get_method(row['method']).summary}")
    print("\nwayex runs on --algo sac (default), td3, ddpg, tqc or crossq; the baselines on SAC (AWAC: its own actor loss).")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from wayex.experiments import CellOutcome, load_sweep, run_sweep
    from wayex.experiments.runner import default_root

    spec = load_sweep(args.sweep)
    root = args.root or default_root(spec.smoked() if args.smoke else spec)
    total = len((spec.smoked() if args.smoke else spec).cells(root))
    at_once = "as many at once as the cluster has CPUs" if args.address else f"{args.workers} at once"
    print(f"sweep {spec.name}{' (smoke)' if args.smoke else ''}: {total} cells under {root}, engine {args.engine}, "
          f"{at_once}", flush=True)
    seen: list[CellOutcome] = []

    def progress(outcome: CellOutcome) -> None:
        seen.append(outcome)
        result = (f"{outcome.timesteps} steps, final success {outcome.final_success_demo:.2f}"
                  if outcome.final_success_demo is not None else outcome.error)
        print(f"[{len(seen)}/{total}] {outcome.name}: {outcome.status} ({result}, {outcome.seconds:.0f} s)", flush=True)

    outcomes = run_sweep(spec, root=root, engine=args.engine, workers=args.workers, address=args.address,
                         smoke=args.smoke, on_outcome=progress)
    failed = [o for o in outcomes if o.status == "failed"]
    interrupted = [o for o in outcomes if o.status == "interrupted"]
    done = len(outcomes) - len(failed) - len(interrupted)
    print(f"summary: {Path(root) / 'summary.csv'}; {done} cells done, {len(failed)} failed, {len(interrupted)} interrupted"
          + (" (run the sweep again to resume them)" if interrupted else ""))
    for outcome in failed:
        print(f"  failed: {outcome.name}: {outcome.error} (log: {Path(root) / 'logs' / (outcome.name + '.log')})")
    return 130 if interrupted else 1 if failed else 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from wayex.experiments.plots import plot_success

    path = plot_success(args.path, out=args.out, x=args.x, band=args.band, metric=args.metric)
    print(f"written: {path}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from wayex.experiments.report import write_report

    path = write_report(args.sweep_dir, out=args.out, metric=args.metric)
    print(f"written: {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The whole command tree."""
    parser = argparse.ArgumentParser(prog="wayex", description="WayEx: learn a robot task from one state-only demonstration.")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="record, inspect, import or export demonstrations").add_subparsers(dest="demo_command", required=True)
    record = demo.add_parser("record", help="record demonstrations with the task's scripted expert")
    record.add_argument("task", help="task id (see `wayex tasks`)")
    record.add_argument("--out", type=Path, required=True, help="output .npz (written atomically)")
    record.add_argument("--episodes", type=int, default=1, help="successful demonstrations to record")
    record.add_argument("--seed", type=int, default=0, help="placement seed of the first episode")
    record.set_defaults(func=_cmd_demo_record)
    info = demo.add_parser("info", help="describe a demonstration file")
    info.add_argument("path", type=Path)
    info.set_defaults(func=_cmd_demo_info)
    imported = demo.add_parser("import", help="read demonstrations from a local Minari dataset (under MINARI_DATASETS_PATH)")
    imported.add_argument("dataset_id", help="the Minari dataset id, e.g. wayex/door-open-v0 (never downloaded)")
    imported.add_argument("--task", help="task the observations belong to; needed unless wayex exported the dataset")
    imported.add_argument("--out", type=Path, required=True, help="output .npz (written atomically)")
    imported.add_argument("--episodes", type=int, default=None, help="take only the first N demonstrations (default: all)")
    imported.add_argument("--include-failed", action="store_true", help="keep the episodes that did not succeed too")
    imported.set_defaults(func=_cmd_demo_import)
    exported = demo.add_parser("export", help="write a demonstration file as a new local Minari dataset")
    exported.add_argument("path", type=Path, help="a demonstration file with observations and actions (`wayex demo record`)")
    exported.add_argument("dataset_id", help="the new dataset's id, (namespace/)name-v<version>")
    exported.add_argument("--author", default="wayex", help="author in the dataset's metadata")
    exported.add_argument("--description", default=None, help="description in the dataset's metadata")
    exported.set_defaults(func=_cmd_demo_export)

    train = sub.add_parser("train", help="train a policy (WayEx by default)")
    train.add_argument("task", nargs="?", default=None, help="task id (see `wayex tasks`); optional with --resume")
    train.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR",
                       help="continue an interrupted run from its last checkpoint, with the settings of its config.yaml")
    train.add_argument("--restart", action="store_true", help="with --resume: begin the run again from step 0 with its "
                       "config.yaml, its earlier files moved into RUN_DIR/previous-<n>/ (the way on from a damaged checkpoint)")
    train.add_argument("--branch", type=Path, default=None, metavar="NEW_DIR",
                       help="with --resume: train a new run in NEW_DIR from RUN_DIR's checkpoint (RUN_DIR is only read), "
                            "with --learning-rate, --tau, --batch-size, --target-entropy or --far-bootstrap changed; "
                            "NEW_DIR/branch.json says what changed")
    train.add_argument("--help-config", action="store_true",
                       help="print every resolved setting of this run and where it came from (given, task, preset, default), then exit")
    add_setting_options(train, skip={"task"})
    train.set_defaults(func=_cmd_train)

    evaluate = sub.add_parser("eval", help="evaluate a trained run folder")
    evaluate.add_argument("run_dir", type=Path)
    evaluate.add_argument("--episodes", type=int, default=20, help="episodes per placement")
    evaluate.add_argument("--seed", type=int, default=12345, help="placement seed")
    evaluate.add_argument("--deterministic", action=argparse.BooleanOptionalAction, default=False,
                          help="use the mean action (from the demo's fixed start this gives one episode repeated)")
    evaluate.add_argument("--best", action="store_true",
                          help="evaluate the best policy the run's evaluations saw (best_model.zip), not the last; "
                               "its trained sigma is that evaluation's (best.json)")
    evaluate.add_argument("--map", action="store_true",
                          help="instead, a success map: a grid over the two placement entries that vary most "
                               "(the others at the demo's), saved as CSV and PNG with the demo's placement marked")
    evaluate.add_argument("--map-grid", type=int, default=6, help="--map: points per axis")
    evaluate.add_argument("--map-episodes", type=int, default=4, help="--map: episodes per point")
    evaluate.add_argument("--demo-states", action="store_true",
                          help="instead, success from the demo's own states (restored as --demo-starts does in "
                               "training): where along the demo the policy can finish, saved as CSV and PNG with "
                               "the run's last demo-start curriculum position marked")
    evaluate.add_argument("--demo-states-stride", type=int, default=5, help="--demo-states: demo states between two starts")
    evaluate.add_argument("--demo-states-episodes", type=int, default=4, help="--demo-states: episodes per start state")
    evaluate.set_defaults(func=_cmd_eval)

    grid = sub.add_parser("gridworld", help="the grid-world toy of Fig. 2: Bellman vs WayEx values")
    grid.add_argument("--size", type=int, default=7)
    grid.add_argument("--seed", type=int, default=0)
    grid.add_argument("--out", type=Path, default=Path("gridworld.png"))
    grid.set_defaults(func=_cmd_gridworld)

    tasks = sub.add_parser("tasks", help="list the tasks, their features and the measured success of their scripted demos")
    tasks.add_argument("--all", action="store_true", help="also every Meta-World v3 env with a scripted policy (metaworld/<env-name>)")
    tasks.set_defaults(func=_cmd_tasks)

    methods = sub.add_parser("methods", help="list the methods and what each needs (the paper's Table I)")
    methods.set_defaults(func=_cmd_methods)

    sweep = sub.add_parser("sweep", help="run a grid of tasks x methods x seeds from a YAML file (sweeps/)")
    sweep.add_argument("sweep", type=Path, help="the sweep file (see sweeps/ and `wayex.experiments.sweep`)")
    sweep.add_argument("--engine", choices=["local", "ray"], default="local",
                       help="local: a process pool here; ray: Ray Tune (pip install 'wayex[ray]')")
    sweep.add_argument("--workers", type=int, default=1, help="cells at once (one CPU and one torch thread each)")
    sweep.add_argument("--address", default=None, help="Ray: address of an existing cluster (default: start a local Ray)")
    sweep.add_argument("--root", type=Path, default=None,
                       help="folder of the cells' run folders (default: runs/sweeps/<name>, <name>-smoke with --smoke)")
    sweep.add_argument("--smoke", action="store_true", help="the sweep file's smoke budget: the same grid in minutes")
    sweep.set_defaults(func=_cmd_sweep)

    plot = sub.add_parser("plot", help="success curves of runs or a sweep: a panel per task, a line per method")
    plot.add_argument("path", type=Path, help="a run folder, a sweep root, or a folder of run folders")
    plot.add_argument("--out", type=Path, default=None, help="PNG to write (default: <path>/success_<x>.png)")
    plot.add_argument("--x", choices=["steps", "epochs"], default="steps", help="env steps, or epochs of 40,000 steps (the paper)")
    plot.add_argument("--band", choices=["std", "sem"], default="std", help="shaded band over seeds: std (the paper) or standard error")
    plot.add_argument("--metric", choices=["success_demo", "success_sigma", "success_full", "demo_progress"], default="success_demo",
                      help="success at the demo's start/goal, at the current sigma or on the task's full start/goal "
                           "distribution (success_full), or demo_progress: the fraction of the demo the evaluation "
                           "episodes reached")
    plot.set_defaults(func=_cmd_plot)

    report = sub.add_parser("report", help="Markdown report of a sweep: figures, final success, steps to 80 %%, IQM")
    report.add_argument("sweep_dir", type=Path, help="a sweep root (or any folder of run folders)")
    report.add_argument("--out", type=Path, default=None, help="the Markdown file (default: <sweep_dir>/report.md)")
    report.add_argument("--metric", choices=["success_demo", "success_sigma", "success_full"], default="success_demo",
                        help="success at the demo's start/goal, at the current sigma, or on the task's full "
                             "start/goal distribution (success_full)")
    report.set_defaults(func=_cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``wayex`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except (WayexError, ValueError) as exc:
        print(f"wayex: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"wayex: interrupted{': ' + str(exc) if str(exc) else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())

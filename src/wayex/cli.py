"""The ``wayex`` command line: parses, calls the library, prints. Nothing else lives here."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from wayex.config_cli import add_dataclass_options, dataclass_from_args
from wayex.errors import WayexError
from wayex.training.config import TrainConfig


def _cmd_demo_record(args: argparse.Namespace) -> int:
    from wayex.demo import save_demos
    from wayex.experts import record_demos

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
        placement = "none" if demo.placement is None else " ".join(f"{x:.4f}" for x in demo.placement)
        print(f"demo {i}: {demo.num_states} states, seed {demo.seed}, success {demo.success}, {actions}, "
              f"source {demo.source}, placement [{placement}]")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from wayex.training import train

    config = dataclass_from_args(TrainConfig, args)
    result = train(config)
    last = result.evaluations[-1]
    print(f"run folder: {result.run_dir}")
    print(f"final success at the demo's start/goal: {last['success_demo']:.2f} (at sigma {last['sigma']:.3f}: {last['success_sigma']:.2f})")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from wayex.evaluate import evaluate_run

    report = evaluate_run(args.run_dir, episodes=args.episodes, seed=args.seed, deterministic=args.deterministic)
    for name, result in report["placements"].items():
        print(f"{name:24s} success {result['success_rate']:.2f}  mean return {result['mean_return']:.1f}  "
              f"({result['episodes']} episodes)")
    print(f"written: {report['path']}")
    return 0


def _cmd_gridworld(args: argparse.Namespace) -> int:
    from wayex.tasks.gridworld import run_gridworld

    text = run_gridworld(size=args.size, seed=args.seed, out=args.out)
    print(text)
    return 0


def _cmd_tasks(args: argparse.Namespace) -> int:
    from wayex.tasks import get_task, task_ids

    for task_id in task_ids():
        spec = get_task(task_id).spec
        print(f"{task_id}: {spec.description}")
        print(f"  family {spec.family}, episode length {spec.episode_length}, {spec.num_features} features:")
        print("  " + ", ".join(spec.feature_names))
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
    print("\nwayex runs on --algo sac (default), td3, ddpg or tqc; the baselines on SAC (AWAC: its own actor loss).")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The whole command tree."""
    parser = argparse.ArgumentParser(prog="wayex", description="WayEx: learn a robot task from one state-only demonstration.")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="record or inspect demonstrations").add_subparsers(dest="demo_command", required=True)
    record = demo.add_parser("record", help="record demonstrations with the task's scripted expert")
    record.add_argument("task", help="task id (see `wayex tasks`)")
    record.add_argument("--out", type=Path, required=True, help="output .npz (written atomically)")
    record.add_argument("--episodes", type=int, default=1, help="successful demonstrations to record")
    record.add_argument("--seed", type=int, default=0, help="placement seed of the first episode")
    record.set_defaults(func=_cmd_demo_record)
    info = demo.add_parser("info", help="describe a demonstration file")
    info.add_argument("path", type=Path)
    info.set_defaults(func=_cmd_demo_info)

    train = sub.add_parser("train", help="train a policy (WayEx by default)", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    train.add_argument("task", help="task id (see `wayex tasks`)")
    add_dataclass_options(train, TrainConfig, skip={"task"})
    train.set_defaults(func=_cmd_train)

    evaluate = sub.add_parser("eval", help="evaluate a trained run folder")
    evaluate.add_argument("run_dir", type=Path)
    evaluate.add_argument("--episodes", type=int, default=20, help="episodes per placement")
    evaluate.add_argument("--seed", type=int, default=12345, help="placement seed")
    evaluate.add_argument("--deterministic", action=argparse.BooleanOptionalAction, default=False,
                          help="use the mean action (from the demo's fixed start this gives one episode repeated)")
    evaluate.set_defaults(func=_cmd_eval)

    grid = sub.add_parser("gridworld", help="the grid-world toy of Fig. 2: Bellman vs WayEx values")
    grid.add_argument("--size", type=int, default=7)
    grid.add_argument("--seed", type=int, default=0)
    grid.add_argument("--out", type=Path, default=Path("gridworld.png"))
    grid.set_defaults(func=_cmd_gridworld)

    tasks = sub.add_parser("tasks", help="list the tasks")
    tasks.set_defaults(func=_cmd_tasks)

    methods = sub.add_parser("methods", help="list the methods and what each needs (the paper's Table I)")
    methods.set_defaults(func=_cmd_methods)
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

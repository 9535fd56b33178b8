"""Benchmark: training throughput of plain SB3 SAC and wayex's WayEx-SAC on door-open.

Reports, in one run and on the machine where it runs: the matmul GFLOP/s of the CPU (or GPU), the
FLOPs of one SAC update, hence the update-rate limit, and the env steps/s (one gradient step per
env step) of SB3's SAC and of WayEx-SAC, at batch 256 and 2048; plus a breakdown of where a WayEx
training step spends its time (update, action selection, env step, waypoint reward, buffer add).
Writes ``throughput.json`` into ``--out``.

    python benchmarks/throughput.py --steps 1500 --batch-sizes 256 2048

Run it on an otherwise idle machine: the numbers are wall-clock rates.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch as th


def matmul_gflops(size: int = 1024, repeats: int = 30, device: str = "cpu") -> float:
    a = th.randn(size, size, device=device)
    b = th.randn(size, size, device=device)
    for _ in range(3):
        a @ b
    if device == "cuda":
        th.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    if device == "cuda":
        th.cuda.synchronize()
    return 2 * size**3 * repeats / (time.perf_counter() - start) / 1e9


def sac_update_gflop(obs_dim: int, act_dim: int, hidden: tuple[int, ...], batch: int) -> float:
    """FLOPs of one SAC update: 2 actor forwards + 1 backward, 6 critic forwards + 2x2 backwards.

    A dense layer costs 2*in*out FLOPs per sample forward and twice that backward.
    """
    def mlp(inp: int, out: int) -> int:
        sizes = (inp, *hidden, out)
        return sum(2 * a * b for a, b in zip(sizes, sizes[1:]))

    actor = mlp(obs_dim, 2 * act_dim)
    critic = mlp(obs_dim + act_dim, 1)
    forward = 2 * actor + 6 * critic
    backward = 2 * actor + 4 * 2 * critic
    return (forward + backward) * batch / 1e9


def measure(algo: str, batch: int, steps: int, warmup: int, device: str) -> dict:
    from stable_baselines3 import SAC

    from wayex.algorithms import WayExSAC
    from wayex.experts import record_demos
    from wayex.training.config import TrainConfig
    from wayex.training.run import build_rewarder
    from wayex.tasks import make_env
    from wayex.wrappers import WaypointRewardWrapper
    from stable_baselines3.common.vec_env import DummyVecEnv
    from stable_baselines3.common.monitor import Monitor

    demo = record_demos("door-open", seed=0)[0]
    env = make_env("door-open", seed=0)
    env.set_placement("demo", demo.placement)
    kwargs = dict(batch_size=batch, learning_starts=warmup, buffer_size=steps + warmup, seed=0, device=device, verbose=0)
    if algo == "wayex":
        rewarder = build_rewarder(TrainConfig(), demo)
        vec = DummyVecEnv([lambda: Monitor(WaypointRewardWrapper(env, rewarder))])
        model = WayExSAC("MlpPolicy", vec, **kwargs)
    else:
        vec = DummyVecEnv([lambda: Monitor(env)])
        model = SAC("MlpPolicy", vec, **kwargs)
    model.learn(warmup)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    elapsed = time.perf_counter() - start
    breakdown = profile_step(model, env, rewarder if algo == "wayex" else None, batch) if algo == "wayex" else None
    return {"algo": algo, "batch_size": batch, "steps": steps, "steps_per_s": steps / elapsed, "breakdown_ms": breakdown}


def profile_step(model, env, rewarder, batch: int, n: int = 200) -> dict:
    obs, info = env.reset(seed=0)
    timings = {"update": 0.0, "action_selection": 0.0, "env_step": 0.0, "waypoint_reward": 0.0}
    for _ in range(n):
        t0 = time.perf_counter()
        action, _ = model.predict(obs, deterministic=False)
        t1 = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(action)
        t2 = time.perf_counter()
        rewarder.compute(info["features"])
        t3 = time.perf_counter()
        model.train(gradient_steps=1, batch_size=batch)
        t4 = time.perf_counter()
        timings["action_selection"] += t1 - t0
        timings["env_step"] += t2 - t1
        timings["waypoint_reward"] += t3 - t2
        timings["update"] += t4 - t3
        if terminated or truncated:
            obs, info = env.reset()
    return {k: 1000 * v / n for k, v in timings.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1500, help="measured env steps per configuration")
    parser.add_argument("--warmup", type=int, default=300, help="steps before measuring (filled buffer, no updates)")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[256, 2048])
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    args = parser.parse_args()
    if args.threads:
        th.set_num_threads(args.threads)
    gflops = matmul_gflops(device=args.device)
    results = {"machine": platform.processor() or platform.machine(), "torch_threads": th.get_num_threads(),
               "device": args.device, "matmul_gflops": gflops, "runs": []}
    for batch in args.batch_sizes:
        update = sac_update_gflop(39, 4, (256, 256), batch)
        limit = gflops / update
        for algo in ("sb3-sac", "wayex"):
            run = measure(algo, batch, args.steps, args.warmup, args.device)
            run.update(update_gflop=update, limit_updates_per_s=limit, fraction_of_limit=run["steps_per_s"] / limit)
            results["runs"].append(run)
            print(f"batch {batch:5d} {algo:8s}: {run['steps_per_s']:6.1f} steps/s = {100 * run['fraction_of_limit']:5.1f} % "
                  f"of the limit {limit:6.1f} ({update:.2f} GFLOP/update at {gflops:.0f} GFLOP/s)", flush=True)
            if run["breakdown_ms"]:
                print("    ms per step: " + ", ".join(f"{k} {v:.2f}" for k, v in run["breakdown_ms"].items()))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "throughput.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

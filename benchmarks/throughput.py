"""Benchmark: training throughput of plain SB3 SAC and wayex's WayEx-SAC (reference and fast update) on door-open.

Reports, in one run and on the machine where it runs: the matmul GFLOP/s of the CPU (or GPU), both
for one big square matmul and at the real shapes of a SAC update (B x 43 @ 43 x 256, B x 256 @
256 x 256, ... forward and backward), hence two update-rate limits: the big-matmul peak overstates
what small layers reach. Then the env steps/s (one gradient step per env step) of SB3's SAC, of
WayEx-SAC with the reference update and with ``fast_update=True``, at batch 256 and 2048, measured
in interleaved rounds (each algorithm in turn), so that a machine shared with other work slows all
three alike; plus a breakdown of where a WayEx training step spends its time (update, buffer
sample, action selection, env step, waypoint reward, buffer add). With ``--crossq-widths``, also
WayEx on CrossQ (``wayex-crossq-W``: a [256, 256] actor and [W, W] critics, as ``--algo crossq
--critic-net-arch W W`` trains), since CrossQ's cost on a CPU is its critic's matmuls. Writes
``throughput.json`` into ``--out``.

    python benchmarks/throughput.py --steps 1500 --batch-sizes 256 2048
    python benchmarks/throughput.py --batch-sizes 256 --crossq-widths 256 512 1024 --threads 1 --out docs/results/throughput_crossq

Rates are wall-clock: on a busy machine read the ratios between the algorithms, not the absolute
numbers, and pin ``--threads`` to the cores that are free (spinning threads on busy cores are slow).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch as th


def matmul_gflops(size: int = 1024, repeats: int = 30, device: str = "cpu") -> float:
    """GFLOP/s of one big square matmul, the best of ``repeats`` (as :func:`shape_gflops` takes the best)."""
    a = th.randn(size, size, device=device)
    b = th.randn(size, size, device=device)
    for _ in range(3):
        a @ b
    best = float("inf")
    for _ in range(repeats):
        if device == "cuda":
            th.cuda.synchronize()
        start = time.perf_counter()
        a @ b
        if device == "cuda":
            th.cuda.synchronize()
        best = min(best, time.perf_counter() - start)
    return 2 * size**3 / best / 1e9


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


def update_matmuls(obs_dim: int, act_dim: int, hidden: tuple[int, ...], batch: int, *, fast: bool = False) -> list[tuple[str, int, int, int]]:
    """The matmuls of one SAC update as (kind, m, k, n): ``fwd`` X @ W^T, ``dX`` dY @ W, ``dW`` dY^T @ X.

    Forward: the actor at s (grad) and s' (target), the 2 target critics at s', the 2 critics at
    (s, a) and at (s, a_pi). Backward: the critic loss (dW of every layer, dX but for the first),
    the actor loss through the critics (dX of every layer, for a_pi; SB3 also computes their dW,
    which ``fast`` skips) and through the actor (dW of every layer, dX but for the first).
    The actor's mean and log-std heads count as one layer of twice the width.
    """
    def layers(inp: int, out: int) -> list[tuple[int, int]]:
        sizes = (inp, *hidden, out)
        return list(zip(sizes, sizes[1:]))

    actor, critic = layers(obs_dim, 2 * act_dim), layers(obs_dim + act_dim, 1)
    ops: list[tuple[str, int, int, int]] = []

    def forward(net: list[tuple[int, int]], times: int) -> None:
        ops.extend(("fwd", batch, k, n) for k, n in net for _ in range(times))

    def backward(net: list[tuple[int, int]], times: int, *, weights: bool, first_input: bool) -> None:
        for i, (k, n) in enumerate(net):
            for _ in range(times):
                if weights:
                    ops.append(("dW", n, batch, k))
                if i > 0 or first_input:
                    ops.append(("dX", batch, n, k))

    forward(actor, 2)
    forward(critic, 6)
    backward(critic, 2, weights=True, first_input=False)  # critic loss
    backward(critic, 2, weights=not fast, first_input=True)  # actor loss through the critics
    backward(actor, 1, weights=True, first_input=False)  # actor loss through the actor
    return ops


def shape_gflops(ops: list[tuple[str, int, int, int]], device: str, min_time: float = 0.05) -> dict[tuple[str, int, int, int], float]:
    """GFLOP/s of each distinct matmul of ``ops``, in the layouts autograd uses (weights stored out x in)."""
    rates = {}
    for op in sorted(set(ops)):
        kind, m, k, n = op
        if kind == "fwd":  # Y = X @ W^T + b, W (n, k)
            x, w, b = th.randn(m, k, device=device), th.randn(n, k, device=device), th.randn(n, device=device)
            run = lambda: th.addmm(b, x, w.t())  # noqa: E731
        elif kind == "dX":  # dX = dY @ W, W (k, n) here as (out, in) = (k, n)
            dy, w = th.randn(m, k, device=device), th.randn(k, n, device=device)
            run = lambda: dy @ w  # noqa: E731
        else:  # dW = dY^T @ X: (n_out, B) @ (B, n_in)
            dy, x = th.randn(k, m, device=device), th.randn(k, n, device=device)
            run = lambda: dy.t() @ x  # noqa: E731
        for _ in range(3):
            run()
        repeats, elapsed = 0, 0.0
        best = float("inf")
        while elapsed < min_time or repeats < 5:
            if device == "cuda":
                th.cuda.synchronize()
            start = time.perf_counter()
            run()
            if device == "cuda":
                th.cuda.synchronize()
            took = time.perf_counter() - start
            best, elapsed, repeats = min(best, took), elapsed + took, repeats + 1
        rates[op] = 2 * m * k * n / best / 1e9
    return rates


def limits(batch: int, peak_gflops: float, device: str, hidden: tuple[int, ...] = (256, 256)) -> dict:
    """Update-rate limits of SB3's update: all FLOPs at the big-matmul peak, and each matmul at its shape's rate."""
    ops = update_matmuls(39, 4, hidden, batch)
    rates = shape_gflops(ops, device)
    flops = sum(2 * m * k * n for _, m, k, n in ops)
    matmul_time = sum(2 * m * k * n / 1e9 / rates[(kind, m, k, n)] for kind, m, k, n in ops)
    fast_flops = sum(2 * m * k * n for _, m, k, n in update_matmuls(39, 4, hidden, batch, fast=True))
    return {
        "update_gflop_matmul": flops / 1e9,
        "fast_update_gflop_matmul": fast_flops / 1e9,
        "limit_peak_updates_per_s": peak_gflops / (flops / 1e9),
        "limit_shapes_updates_per_s": 1.0 / matmul_time,
        "shape_gflops": {f"{kind} {m}x{k}@{k}x{n}": round(rate, 1) for (kind, m, k, n), rate in rates.items()},
    }


ALGOS = ("sb3-sac", "wayex", "wayex-fast")
SBX_ALGO = "sbx-sac"  # measured too where sbx (``pip install sbx-rl``, the JAX port of SB3) imports
COMPILED_ALGO = "wayex-fast-compiled"  # the fast update with torch.compile'd actor and critic forwards


CROSSQ_PREFIX = "wayex-crossq-"  # followed by the critics' width


def crossq_width(algo: str) -> int | None:
    """The critics' width of a ``wayex-crossq-W`` algorithm, None for any other.

    >>> crossq_width("wayex-crossq-512"), crossq_width("wayex")
    (512, None)
    """
    return int(algo[len(CROSSQ_PREFIX):]) if algo.startswith(CROSSQ_PREFIX) else None


def algorithms(include_sbx: bool, include_compiled: bool = False, crossq_widths: tuple[int, ...] = ()) -> tuple[str, ...]:
    """The algorithms to measure: :data:`ALGOS`, the compiled variant if asked for, WayEx on CrossQ
    at each critic width asked for, and sbx's SAC where asked for and installed."""
    algos = (*ALGOS, COMPILED_ALGO) if include_compiled else ALGOS
    algos = (*algos, *(f"{CROSSQ_PREFIX}{width}" for width in crossq_widths))
    if not include_sbx:
        return algos
    try:
        import sbx  # noqa: F401
    except ImportError:
        print("sbx is not installed (pip install sbx-rl): measuring the torch algorithms only", flush=True)
        return algos
    return (*algos, SBX_ALGO)


def compile_forwards(model) -> None:
    """torch.compile (inductor) each network's forward in place: the parameters and the state dict
    stay the module's own, so the model still saves as SB3's; AOTAutograd compiles the backward too."""
    for module in (model.actor, model.critic, model.critic_target):
        module.forward = th.compile(module.forward, dynamic=False)
BUFFER_INFO = {"waypoint_value": 0.0, "waypoint_value_prev": 0.0, "waypoint_proximal": 0.0, "waypoint_advanced": 0.0}


def build(algo: str, batch: int, buffer_size: int, warmup: int, device: str) -> tuple:
    """A model of ``algo`` on door-open, its buffer filled by ``warmup`` random steps; with its env and rewarder."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from wayex.algorithms import WayExCrossQ, WayExSAC
    from wayex.experts import record_demos
    from wayex.method_building import network_architecture
    from wayex.tasks import make_env
    from wayex.training.settings import resolve_config
    from wayex.training.run import build_rewarder
    from wayex.wrappers import WaypointRewardWrapper

    demo = record_demos("door-open", seed=0)[0]
    env = make_env("door-open", seed=0)
    env.set_placement("demo", demo.placement)
    kwargs = dict(batch_size=batch, learning_starts=warmup, buffer_size=buffer_size, seed=0, device=device, verbose=0)
    rewarder = None
    if algo.startswith("wayex"):
        rewarder = build_rewarder(resolve_config(), demo)
        vec = DummyVecEnv([lambda: Monitor(WaypointRewardWrapper(env, rewarder))])
        width = crossq_width(algo)
        if width is not None:
            agent = resolve_config(algo="crossq", critic_net_arch=(width, width)).agent  # as `wayex train` sizes them
            model = WayExCrossQ("MlpPolicy", vec, policy_kwargs={"net_arch": network_architecture(agent)}, **kwargs)
        else:
            model = WayExSAC("MlpPolicy", vec, fast_update=algo in ("wayex-fast", COMPILED_ALGO), **kwargs)
        if algo == COMPILED_ALGO:
            compile_forwards(model)
    elif algo == SBX_ALGO:
        from sbx import SAC as SbxSAC

        vec = DummyVecEnv([lambda: Monitor(env)])
        model = SbxSAC("MlpPolicy", vec, **kwargs)  # its defaults: [256, 256], one update per step, like SB3's
    else:
        vec = DummyVecEnv([lambda: Monitor(env)])
        model = SAC("MlpPolicy", vec, **kwargs)
    model.learn(warmup)
    return model, env, rewarder


def measure(batch: int, steps: int, warmup: int, rounds: int, device: str, algos: tuple[str, ...] = ALGOS) -> list[dict]:
    """Env steps/s of every algorithm of ``algos``, in ``rounds`` interleaved rounds of ``steps // rounds`` steps.

    Each round runs the algorithms in turn, so that load from elsewhere hits all of them alike;
    the rate reported is the median over the rounds, with the best next to it.
    """
    chunk = max(1, steps // rounds)
    built = {algo: build(algo, batch, warmup + chunk * rounds, warmup, device) for algo in algos}
    rates: dict[str, list[float]] = {algo: [] for algo in algos}
    for _ in range(rounds):
        for algo, (model, _, _) in built.items():
            start = time.perf_counter()
            model.learn(chunk, reset_num_timesteps=False)
            rates[algo].append(chunk / (time.perf_counter() - start))
    runs = []
    for algo, (model, env, rewarder) in built.items():
        breakdown = profile_step(model, env, rewarder, batch) if rewarder is not None else None
        if algo in (SBX_ALGO, COMPILED_ALGO):  # the first learn() call compiles: the first round is not a rate
            rates[algo] = rates[algo][1:] or rates[algo]
        runs.append({"algo": algo, "batch_size": batch, "steps": chunk * rounds, "rounds": rounds,
                     "steps_per_s": float(np.median(rates[algo])), "steps_per_s_best": max(rates[algo]),
                     "steps_per_s_rounds": rates[algo], "breakdown_ms": breakdown})
    return runs


def profile_step(model, env, rewarder, batch: int, n: int = 100) -> dict:
    """Mean ms per training step in each part: the update (sample included), its buffer sample
    alone, action, env, waypoint reward, knowledge expansion (Eq. 4's bookkeeping at each episode
    end, and the new sigma handed to the env), buffer add."""
    from wayex.curriculum import ExpansionConfig, SigmaSchedule

    # a window of one episode and no success needed: every episode end moves sigma, the costliest case
    schedule = SigmaSchedule(ExpansionConfig(window_episodes=1, min_success_rate=0.0))
    obs, info = env.reset(seed=0)
    parts = ("update", "buffer_sample", "action_selection", "env_step", "waypoint_reward", "curriculum", "buffer_add")
    timings = dict.fromkeys(parts, 0.0)
    buffer = model.replay_buffer
    for step in range(n):
        t0 = time.perf_counter()
        action, _ = model.predict(obs, deterministic=False)
        t1 = time.perf_counter()
        next_obs, reward, terminated, truncated, info = env.step(action)
        t2 = time.perf_counter()
        rewarder.compute(info["features"])
        t3 = time.perf_counter()
        # every 10th step counts as an episode end (an over-count: episodes are 50-150 steps long)
        if (terminated or truncated or step % 10 == 9) and schedule.record(bool(info.get("is_success", False))):
            env.set_sigma(0.0)  # the call a sigma change makes; 0 keeps the demo's start/goal for the profile
        t3b = time.perf_counter()
        # the values themselves do not matter here, only what storing a transition costs
        buffer.add(obs[None], next_obs[None], action[None], np.array([reward]), np.array([terminated]), [BUFFER_INFO])
        t4 = time.perf_counter()
        buffer.sample(batch)
        t5 = time.perf_counter()
        model.train(gradient_steps=1, batch_size=batch)
        t6 = time.perf_counter()
        for key, took in zip(("action_selection", "env_step", "waypoint_reward", "curriculum", "buffer_add", "buffer_sample", "update"),
                             (t1 - t0, t2 - t1, t3 - t2, t3b - t3, t4 - t3b, t5 - t4, t6 - t5)):
            timings[key] += took
        obs = next_obs
        if terminated or truncated:
            obs, info = env.reset()
    return {k: 1000 * v / n for k, v in timings.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=1500, help="measured env steps per algorithm and batch size")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds the steps are split into")
    parser.add_argument("--warmup", type=int, default=300, help="steps before measuring (filled buffer, no updates)")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[256, 2048])
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--compile", action="store_true", help="also measure the fast update with torch.compile'd networks")
    parser.add_argument("--sbx", action="store_true", help="also measure sbx's SAC (JAX; with --threads 1 XLA runs on one thread too)")
    parser.add_argument("--crossq-widths", type=int, nargs="*", default=[],
                        help="also measure WayEx on CrossQ with critics of each of these widths (the actor 256)")
    parser.add_argument("--out", type=Path, default=Path("docs/results"))
    args = parser.parse_args()
    if args.threads:
        th.set_num_threads(args.threads)
        if args.threads == 1:  # XLA reads this when jax is first imported: sbx on one thread too
            os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    gflops = matmul_gflops(device=args.device)
    results = {"machine": platform.processor() or platform.machine(), "torch_threads": th.get_num_threads(),
               "device": args.device, "matmul_gflops": gflops, "command": " ".join(sys.argv), "runs": []}
    for batch in args.batch_sizes:
        update = sac_update_gflop(39, 4, (256, 256), batch)
        limit = gflops / update
        shape = limits(batch, gflops, args.device)
        print(f"batch {batch:5d}: limit {limit:6.1f} updates/s at the {gflops:.0f} GFLOP/s peak ({update:.2f} GFLOP/update), "
              f"{shape['limit_shapes_updates_per_s']:6.1f} at the update's own matmul shapes", flush=True)
        algos = algorithms(args.sbx, args.compile, tuple(args.crossq_widths))
        for run in measure(batch, args.steps, args.warmup, args.rounds, args.device, algos):
            if crossq_width(run["algo"]) is None:  # the limits are those of SAC's update at [256, 256]
                run.update(update_gflop=update, limit_updates_per_s=limit, fraction_of_limit=run["steps_per_s"] / limit,
                           fraction_of_shape_limit=run["steps_per_s"] / shape["limit_shapes_updates_per_s"], **shape)
                of_limits = (f" = {100 * run['fraction_of_limit']:5.1f} % of the peak limit, "
                             f"{100 * run['fraction_of_shape_limit']:5.1f} % of the shape limit,")
            else:
                of_limits = ","
            results["runs"].append(run)
            sb3 = next(r for r in results["runs"] if r["batch_size"] == batch and r["algo"] == "sb3-sac")
            run["times_sb3_sac"] = run["steps_per_s"] / sb3["steps_per_s"]
            print(f"batch {batch:5d} {run['algo']:16s}: {run['steps_per_s']:6.1f} steps/s (best {run['steps_per_s_best']:6.1f})"
                  f"{of_limits} x{run['times_sb3_sac']:.2f} SB3 SAC", flush=True)
            if run["breakdown_ms"]:
                print("    ms per step: " + ", ".join(f"{k} {v:.3f}" for k, v in run["breakdown_ms"].items()))
    from wayex.io import write_text_atomic

    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "throughput.json", json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

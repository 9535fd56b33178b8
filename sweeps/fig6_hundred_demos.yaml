# The paper's Fig. 6: the baselines get 100 expert demonstrations (states and actions); WayEx keeps one
# state-only demo (the sweep gives it 1 whatever `demos` says).
#   wayex sweep sweeps/fig6_hundred_demos.yaml --workers 2
#   wayex sweep sweeps/fig6_hundred_demos.yaml --smoke --workers 2
#   wayex report runs/sweeps/fig6_hundred_demos
# Panels as in the paper: (a-c) the three Meta-World tasks, (d, e) RS-Door and RS-Lift.
# Each cell trains with its task's own settings (`wayex tasks`): on assembly and peg-insert-side
# every method starts half its training episodes from demo states (not in the paper; no WayEx run
# learned either task without it); `overrides: {demo_starts: 0}` is the paper's setting.
name: fig6_hundred_demos
description: "SAC + RB, SAC + MCAC, AWAC, AWAC + MCAC with 100 expert demos; WayEx with one (the paper's Fig. 6)"
tasks: [door-open, peg-insert-side, assembly, rs-door, rs-lift]
methods: [wayex, sac-rb, sac-mcac, awac, awac-mcac]
seeds: [0, 1, 2, 3]          # each seed records its own 100 demos (from placement seed = run seed)
demos: 100
epochs: 25                   # epochs of 40,000 env steps
overrides:
  eval_freq: 10000
  eval_episodes: 10
smoke:
  steps: 1500
  seeds: [0]
  overrides: {eval_freq: 500, eval_episodes: 2, batch_size: 64, net_arch: [64, 64], learning_starts: 600,
              waypoint_warmup_steps: 100, pretrain_steps: 200, buffer_size: 5000}

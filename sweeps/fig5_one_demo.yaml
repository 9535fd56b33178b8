# The paper's Fig. 5: one expert demonstration for everyone. WayEx reads its states only; the baselines
# also read its actions (SAC + RB, SAC + MCAC) and AWAC pre-trains on it (25,000 steps, the paper's).
#   wayex sweep sweeps/fig5_one_demo.yaml --workers 2
#   wayex sweep sweeps/fig5_one_demo.yaml --smoke --workers 2
#   wayex report runs/sweeps/fig5_one_demo
# Tasks as the paper's text on Fig. 5: the three Meta-World tasks, RS-Door and RS-Lift.
# Each cell trains with its task's own settings (`wayex tasks`): on assembly and peg-insert-side
# every method starts half its training episodes from demo states (not in the paper; no WayEx run
# learned either task without it); `overrides: {demo_starts: 0}` is the paper's setting.
name: fig5_one_demo
description: "WayEx vs SAC + RB, SAC + MCAC, AWAC, AWAC + MCAC with one expert demo (the paper's Fig. 5)"
tasks: [door-open, peg-insert-side, assembly, rs-door, rs-lift]
methods: [wayex, sac-rb, sac-mcac, awac, awac-mcac]
seeds: [0, 1, 2, 3]          # a different single demo per seed
demos: 1
epochs: 25                   # epochs of 40,000 env steps
overrides:
  eval_freq: 10000
  eval_episodes: 10
smoke:
  steps: 1500
  seeds: [0]
  overrides: {eval_freq: 500, eval_episodes: 2, batch_size: 64, net_arch: [64, 64], learning_starts: 600,
              waypoint_warmup_steps: 100, pretrain_steps: 200, buffer_size: 5000}

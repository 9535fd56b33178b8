# The paper's Fig. 4: methods that need no expert actions. WayEx (one state-only demo) against SAC on
# the sparse reward (SAC (S)), SAC on the task's dense reward (SAC (D)) and HER.
#   wayex sweep sweeps/fig4_no_action_methods.yaml --workers 2            # runs/sweeps/fig4_no_action_methods
#   wayex sweep sweeps/fig4_no_action_methods.yaml --smoke --workers 2    # the same grid in minutes
#   wayex report runs/sweeps/fig4_no_action_methods
# Panels as in the paper: (a-c) the three Meta-World tasks, (d) pick-and-place. The paper ran HER on
# pick-and-place only ("we encountered difficulties in implementing hindsight experience replay with
# these environments"); wayex has a goal view of every task, so drop `tasks:` under her to run it on all.
# Each cell trains with its task's own settings (`wayex tasks`): on assembly and peg-insert-side
# every method starts half its training episodes from demo states (not in the paper; no WayEx run
# learned either task without it); `overrides: {demo_starts: 0}` is the paper's setting.
name: fig4_no_action_methods
description: "WayEx vs SAC (S), SAC (D) and HER: no expert actions (the paper's Fig. 4)"
tasks: [door-open, peg-insert-side, assembly, pick-and-place]
methods:
  - wayex
  - sac-sparse
  - sac-dense
  - {method: her, tasks: [pick-and-place]}
seeds: [0, 1, 2, 3]          # 4 seeds; each seed records its own demo (placement seed = run seed)
epochs: 25                   # epochs of 40,000 env steps (the paper's unit; it does not state their number)
overrides:
  eval_freq: 10000           # 4 evaluations per epoch
  eval_episodes: 10
smoke:
  steps: 1500
  seeds: [0]
  overrides: {eval_freq: 500, eval_episodes: 2, batch_size: 64, net_arch: [64, 64], learning_starts: 600,
              waypoint_warmup_steps: 100, buffer_size: 5000}

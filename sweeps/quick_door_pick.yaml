# A sweep that fits in about an hour on a 2-core CPU (issue 5's real sweep): WayEx vs SAC (S) vs SAC (D)
# on door-open and pick-and-place, 2 seeds, 12,000 steps each (12 cells, two at a time, ~24 env
# steps/s each once learning starts).
#   wayex sweep sweeps/quick_door_pick.yaml --workers 2
#   wayex report runs/sweeps/quick_door_pick --out docs/results/quick_door_pick/report.md
name: quick_door_pick
description: "WayEx vs SAC (S) vs SAC (D) on door-open and pick-and-place, 2 seeds, 12k steps"
tasks: [door-open, pick-and-place]
methods: [wayex, sac-sparse, sac-dense]
seeds: [0, 1]
steps: 12000
overrides:
  eval_freq: 2000
  eval_episodes: 10
smoke:
  steps: 1500
  seeds: [0]
  overrides: {eval_freq: 500, eval_episodes: 2, batch_size: 64, net_arch: [64, 64], learning_starts: 600,
              waypoint_warmup_steps: 100, buffer_size: 5000}

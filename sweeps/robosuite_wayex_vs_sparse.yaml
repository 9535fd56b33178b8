# Issue 3's learning check on the robosuite tasks: WayEx (one state-only demo) against SAC on the
# sparse reward alone, same seed, same budget, same start/goal (the demo's).
#   wayex sweep sweeps/robosuite_wayex_vs_sparse.yaml --workers 2
#   wayex report runs/sweeps/robosuite_wayex_vs_sparse
# robosuite steps cost ~12 ms here (25 physics substeps at 20 Hz control), so a 20k-step cell takes
# about 15 minutes on one core.
name: robosuite_wayex_vs_sparse
description: "WayEx vs SAC (S) on rs-lift and rs-door, seed 0, 20k steps"
tasks: [rs-lift, rs-door]
methods: [wayex, sac-sparse]
seeds: [0]
steps: 20000
overrides:
  eval_freq: 2500
  eval_episodes: 10
smoke:
  steps: 300
  overrides: {eval_freq: 150, eval_episodes: 1, batch_size: 64, net_arch: [64, 64], learning_starts: 100,
              waypoint_warmup_steps: 50, buffer_size: 2000}

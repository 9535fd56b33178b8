schema_version: 2
task: rs-door
method: wayex
preset: wayex
seed: 1
steps: 30000
demo:
  path: null
  count: 1
  index: 0
  seed: null
reward:
  initial_threshold: 0.02
  step_multiplier: 2.0
  threshold_steps: next
  feature_scale: null
  observe_waypoints: true
  retarget: false
  growth: null
  near:
    slope: 5.0
    radius: null
    window: null
    beyond_window: far
  inside: null
target:
  kind: bound
  far_bootstrap: true
  floor_on: advance
  warmup_steps: 1000
  mc_bound: false
expansion:
  window_episodes: 25
  min_success_rate: 0.05
  sigma_step: 0.001
  initial_sigma: 0.0
  sigma_unit: absolute
  full_share: 0.0
demo_starts:
  probability: 0.5
  step: 5
  window_episodes: 10
  min_success_rate: 0.2
  sampler: uniform
  count: all
  time_limit_ratio: null
  target_entropy: null
forward:
  share: 0.8
  pool: 100
  window_episodes: 10
agent:
  algo: crossq
  batch_size: 256
  learning_rate: 0.0003
  gamma: 0.99
  buffer_size: 1000000
  learning_starts: 1000
  tau: 0.02
  net_arch:
  - 256
  - 256
  critic_net_arch: null
  ent_coef: auto
  target_entropy: null
  action_noise: 0.1
  noise_color: 0.0
  pretrain_steps: 25000
  awac_lambda: 1.0
  her_goals: 4
  device: auto
  torch_threads: 1
  fast_update: false
eval:
  freq: 5000
  episodes: 10
  full_episodes: 20
  deterministic: false
run:
  out: runs/rs_door_crossq_ds05fc08_advance_s1
  checkpoint_freq: null
  keep_checkpoint: true
  progress: false
extra: {}

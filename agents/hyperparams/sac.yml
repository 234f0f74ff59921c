# SAC hyperparameters, keyed by env id (rl-baselines3-zoo layout).
# Keys: agents/config.py (TRAINING_KEYS and SAC's constructor arguments); unknown keys are rejected.
# Override with: python train.py --config my.yml   (same layout, or a flat dict of keys)

hyperloop_env/HyperloopPod-v1:
  # the env defaults: physical actuators (5 kN, 30 Hz lag), noisy sensor observations, roughness
  env_kwargs:
    actuators: physical
    observe: sensors
    scenario: roughness
  # Budget: `python train.py` (no args) must finish in ~15 min on 2 CPU cores, benchmark included.
  # Measured here (2-core VM, torch 2.13 CPU, 1 torch thread, VecNormalize, this config):
  #   net [128, 128], batch 256, train_freq 1, gradient_steps 1: 103-141 env-steps/s (one gradient step per
  #   env step; the low end with a second job on the machine). For comparison (idle): [64, 64] 172/s;
  #   [256, 256] 73/s; [256, 256] with n_envs 4: 297 env-steps/s (74 grad-steps/s); 2 torch threads: 35/s
  #   (OpenMP spinning; hence train.py --threads 1).
  # 80k steps: 779 s of training plus ~40 s for startup, evaluations, checkpoints and the final benchmark.
  # Learning curve of this config (seed 0, Wk RMS on the 2 in-training evaluation seeds): 1.86 (10k), 1.40 (30k),
  # 1.15 (50k), 1.14 (70k) m/s^2; final benchmark (5 seeds) 1.10 against lead_pd 1.41 and lqr (full state) 0.89.
  # The shipped policy is this config with --timesteps 200000: 0.935 (5 seeds), 0.867 on 20 seeds (lead_pd 1.36).
  # What else was tried: CHANGELOG.md, 0.1.0.
  n_timesteps: 80000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  ent_coef: auto
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  frame_stack: 1
  residual: false
  eval_freq: 10000
  eval_seeds: 2
  checkpoint_freq: 10000
  benchmark_seeds: 5

hyperloop_env/QuarterSuspension-v1:
  env_kwargs: {}
  n_timesteps: 80000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128])"
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  n_envs: 1
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  eval_freq: 10000
  checkpoint_freq: 10000

# PPO hyperparameters, keyed by env id (rl-baselines3-zoo layout).
# With n_envs > 1, PPO steps the native batched vector env (hyperloop_env.envs.sb3.make_sb3_vec_env).

hyperloop_env/HyperloopPod-v1:
  # The default of `python train.py`: a residual on LQG (the Kalman filter + tuned LQR of baselines.lqg, rebuilt
  # for each condition), trained on a mixture of every condition of the standard suite (agents.conditions: groups
  # of 8 pods draw a condition per episode, seeds below 1,000,000; the suite's seeds are >= 3,000,000), then
  # benchmarked on the suite (leaderboard.md in the run directory). Why this structure and these numbers
  # (docs/benchmarks.md, "The shipped policies"; what was tried: CHANGELOG.md, 0.2.0): a plain PPO/SAC agent on the mixture stays far above LQG within
  # the 15-minute budget, and a residual with more authority passes sensor noise on to the actuators
  # (flat track: residual scale 0.2 gave 4.7x lead_pd's Wk; 0.1 with the penalty 1.4x) unless its reward is the
  # gain over LQG alone on the same track (residual_paired_reward): without it the residual learned nothing but
  # noise (0.2 % above LQG's Wk), with it the residual at 0.1 is below LQG in every scored condition.
  env_kwargs:
    actuators: physical
    observe: sensors
    scenario: roughness
    reward_weighting: wk  # the comfort term on ISO 2631-1 Wk, the suite's score metric
  conditions: suite:standard
  condition_group_size: 8
  residual: true
  residual_base: lqg
  residual_scale: 0.1
  residual_penalty: 0.5
  # each pod's reward minus a twin's running LQG alone on the same seed (agents.conditions, paired): the same
  # optimum, without the roughness's variance in the return
  residual_paired_reward: true
  # Speed here (2-core VM, 1 torch thread, 64 pods, the LQG base batched per group, the paired twins): about
  # 12,500 env-steps/s on a quiet machine. 5M steps: ~6.5 min, plus ~3 min for the suite on 2 worker processes.
  n_timesteps: 5000000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)"
  n_envs: 64
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  frame_stack: 1
  eval_freq: 1000000
  eval_seeds: 2
  checkpoint_freq: 1000000
  benchmark_seeds: 5
  benchmark_suite: standard

hyperloop_env/QuarterSuspension-v1:
  env_kwargs: {}
  n_timesteps: 2000000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  n_envs: 32
  n_steps: 128
  batch_size: 1024
  n_epochs: 5
  gamma: 0.98
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  eval_freq: 100000
  checkpoint_freq: 200000

# RL protocol (issue 22; python -m agents.rl_protocol): TD3 learning the whole controller (no residual base)
# from the sensors, on the standard suite's mixture of conditions (training seeds < 1,000,000 only), each pod's
# reward minus a twin pod's running passive on the same track (paired_twin, a control variate).
# Speed: 16 pods per vector step and 2 gradient steps per vector step (one per 8 env steps) instead of SB3's one
# per env step: see docs/rl_protocol.md for what was measured.
hyperloop_env/HyperloopPod-v1:
  env_kwargs:
    actuators: physical
    observe: sensors
    scenario: roughness
    reward_weighting: wk
  conditions: suite:standard
  condition_group_size: 8
  paired_twin: passive
  n_envs: 16
  n_timesteps: 500000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 2
  learning_starts: 5000
  noise_type: normal
  noise_std: 0.1
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  residual: false
  eval_conditions: [nominal, roughness_x4, sensor_delay_4, step_1mm]
  eval_freq: 50000
  eval_seeds: 2
  checkpoint_freq: 100000
  benchmark_seeds: 5

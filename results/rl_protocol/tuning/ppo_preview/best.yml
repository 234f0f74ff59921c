hyperloop_env/HyperloopPod-v1:
  env_kwargs:
    observe: state
    preview_s: 0.5
  residual: false
  residual_paired_reward: false
  paired_twin: passive
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1)
  n_timesteps: 3000000
  eval_conditions:
  - nominal
  - roughness_x4
  - sensor_delay_4
  - step_1mm
  eval_freq: 250000
  eval_seeds: 2
  checkpoint_freq: 500000
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  n_steps: 64
  n_epochs: 5
  clip_range: 0.2
  ent_coef: 1.0e-07

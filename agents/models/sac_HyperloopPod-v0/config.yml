# Resolved sac hyperparameters of this run (defaults + --config + flags).
# Reuse with: python train.py --algo sac --env hyperloop_env/HyperloopPod-v0 --config agents/models/sac_HyperloopPod-v0/config.yml
hyperloop_env/HyperloopPod-v0:
  n_timesteps: 200000
  policy: MlpPolicy
  n_envs: 1
  normalize: '{''norm_obs'': True, ''norm_reward'': True}'
  frame_stack: 1
  residual: false
  residual_base: lead_pd
  residual_scale: 0.5
  env_kwargs:
    actuators: physical
    observe: sensors
    scenario: roughness
  eval_freq: 10000
  eval_seeds: 2
  eval_scenarios:
  - roughness
  checkpoint_freq: 10000
  benchmark_seeds: 5
  benchmark_scenarios:
  - roughness
  - bump_5mm
  - step_1mm
  - white_noise_1mm
  - combined_sines
  noise_type: null
  noise_std: 0.1
  policy_kwargs: dict(net_arch=[128, 128])
  learning_rate: 0.0003
  buffer_size: 100000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  ent_coef: auto

# Resolved td3 hyperparameters of this run (defaults + --config + flags).
# Reuse with: python train.py --algo td3 --env hyperloop_env/HyperloopPod-v1 --config /work/main/runs/rl_protocol/runs/td3_preview/runs/td3_seed2/config.yml
hyperloop_env/HyperloopPod-v1:
  n_timesteps: 500000
  policy: MlpPolicy
  n_envs: 16
  normalize: '{''norm_obs'': True, ''norm_reward'': True}'
  frame_stack: 1
  residual: false
  residual_base: lead_pd
  residual_scale: 0.5
  residual_penalty: 0.0
  residual_observe_base: false
  residual_paired_reward: false
  paired_twin: passive
  paired_scale: null
  env_kwargs:
    actuators: physical
    observe: state
    scenario: roughness
    preview_s: 0.5
    reward_weighting: wk
  conditions:
  - {}
  - speed_m_s: 50.0
  - speed_m_s: 100.0
  - speed_m_s: 250.0
  - roughness_A_m: 5.0e-07
  - roughness_A_m: 2.0e-06
  - roughness_A_m: 4.0e-06
  - domain_randomization: 0.2
  - sensor_noise: 10.0
  - sensor_delay_steps: 1
  - sensor_delay_steps: 4
  - actuators:
      mode: physical
      physical_force_limit_N: 4000.0
  - roughness_A_m: 0.0
  - speed_profile:
    - - 0.0
      - 5.0
    - - 150.0
      - 151.72544293818024
  - speed_profile:
    - - 0.0
      - 5.0
    - - 150.0
      - 148.27455706181976
  - scenario: step_1mm
  - scenario: bump_5mm
  - scenario: white_noise_1mm
  - scenario: combined_sines
  condition_group_size: 8
  condition_weights: null
  eval_freq: 50000
  eval_seeds: 2
  eval_scenarios:
  - roughness
  eval_conditions:
  - nominal
  - roughness_x4
  - sensor_delay_4
  - step_1mm
  checkpoint_freq: 100000
  benchmark_seeds: 5
  benchmark_suite: null
  benchmark_scenarios:
  - roughness
  - bump_5mm
  - step_1mm
  - white_noise_1mm
  - combined_sines
  benchmark_baselines:
  - passive
  - lead
  - lead_pd
  - skyhook
  - lqr
  - lqg
  - preview_lqr
  - mpc
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: dict(net_arch=[64, 64])
  learning_rate: 0.001
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  train_freq: 1
  gradient_steps: 2
  learning_starts: 5000
  tau: 0.005

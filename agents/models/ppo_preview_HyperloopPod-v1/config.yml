# Resolved ppo hyperparameters of this run (defaults + --config + flags).
# Reuse with: python train.py --algo ppo --env hyperloop_env/HyperloopPod-v1 --config runs/rl_protocol/runs/ppo_preview/runs/ppo_seed6/config.yml
hyperloop_env/HyperloopPod-v1:
  n_timesteps: 3000000
  policy: MlpPolicy
  n_envs: 64
  normalize: '{''norm_obs'': True, ''norm_reward'': True}'
  frame_stack: 1
  residual: false
  residual_base: lqg
  residual_scale: 0.1
  residual_penalty: 0.5
  residual_observe_base: false
  residual_paired_reward: false
  paired_twin: passive
  paired_scale: null
  env_kwargs:
    actuators: physical
    observe: state
    scenario: roughness
    reward_weighting: wk
    preview_s: 0.5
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
  eval_freq: 250000
  eval_seeds: 2
  eval_scenarios:
  - roughness
  eval_conditions:
  - nominal
  - roughness_x4
  - sensor_delay_4
  - step_1mm
  checkpoint_freq: 500000
  benchmark_seeds: 5
  benchmark_suite: standard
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
  noise_type: null
  noise_std: 0.1
  policy_kwargs: dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0

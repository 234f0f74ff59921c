# Ablation of the RL protocol's SAC speed-up (issue 22, point 4; docs/rl_protocol.md, Speed): sac_sensors.yml
# with SB3's default update ratio, one gradient step per env step (16 pods, 16 gradient steps per vector
# step, against the protocol's 2), on the first 100 k env steps (sac_sensors' curves peak at 150 k). Compared
# with sac_sensors' runs of the same training seeds at equal env steps on the same in-training evaluations.
#   python -m agents.sweep --algo sac --config agents/hyperparams/rl_protocol/ablations/sac_sensors_ratio1.yml \
#       --seeds 0-0 --out runs/rl_protocol/ablations --name sac_sensors_ratio1 --no-benchmark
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
  n_timesteps: 100000
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[64, 64])"
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.005
  train_freq: 1
  gradient_steps: 16
  learning_starts: 5000
  ent_coef: auto
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  residual: false
  eval_conditions: [nominal, roughness_x4, sensor_delay_4, step_1mm]
  eval_freq: 50000
  eval_seeds: 2
  checkpoint_freq: 50000
  benchmark_seeds: 5

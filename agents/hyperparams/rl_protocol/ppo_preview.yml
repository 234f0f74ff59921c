# RL protocol (issue 22): PPO learning the whole controller from the full state + 0.5 s of surveyed guideway ahead
# (what mpc and preview_lqr observe), on the standard suite's mixture, paired with a passive twin.
hyperloop_env/HyperloopPod-v1:
  env_kwargs:
    observe: state
    preview_s: 0.5
  residual: false
  residual_paired_reward: false
  paired_twin: passive
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  n_timesteps: 3000000
  eval_conditions: [nominal, roughness_x4, sensor_delay_4, step_1mm]
  eval_freq: 250000
  eval_seeds: 2
  checkpoint_freq: 500000

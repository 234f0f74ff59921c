# RL protocol (issue 22; python -m agents.rl_protocol): PPO learning the whole controller (no residual base) from
# the sensors, on the standard suite's mixture of conditions (training seeds < 1,000,000 only), each pod's reward
# minus a twin pod's running passive on the same track (paired_twin: a control variate that needs no base
# controller). Over the defaults of agents/hyperparams/ppo.yml these keys change.
hyperloop_env/HyperloopPod-v1:
  env_kwargs:
    observe: sensors
  residual: false
  residual_paired_reward: false
  paired_twin: passive
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
  n_timesteps: 3000000
  # learning curves: these conditions on 2 in-training evaluation seeds (1,000,000 +), every 250k steps
  eval_conditions: [nominal, roughness_x4, sensor_delay_4, step_1mm]
  eval_freq: 250000
  eval_seeds: 2
  checkpoint_freq: 500000

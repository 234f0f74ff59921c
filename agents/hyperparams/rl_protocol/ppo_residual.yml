# RL protocol (issue 22): the shipped default (agents/hyperparams/ppo.yml: PPO residual on LQG over the standard
# suite's mixture, paired with an LQG twin), unchanged but for the learning curves.
hyperloop_env/HyperloopPod-v1:
  eval_conditions: [nominal, roughness_x4, sensor_delay_4, step_1mm]
  eval_freq: 500000
  eval_seeds: 2

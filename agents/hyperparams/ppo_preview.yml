# The preview variant of the shipped policy: the same mixture of the standard suite's conditions and the same
# residual structure, on the preview LQR (baselines.preview_control: full state + 0.5 s of surveyed guideway ahead,
# what mpc and preview_lqr observe) instead of LQG.
#   python train.py --config agents/hyperparams/ppo_preview.yml --name ppo_preview_HyperloopPod_0
# Over the default config (agents/hyperparams/ppo.yml, HyperloopPod-v1) these keys change:
hyperloop_env/HyperloopPod-v1:
  env_kwargs:
    observe: state
    preview_s: 0.5
  residual_base: preview_lqr

# NoisyA3C hyperparameters in rl-baselines3-zoo's format: blocks `default`, `atari`, then one per
# environment id. Used by `noisy-a3c train|compare` and, through `--conf-file`, by rl_zoo3.
default:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'NoisyMlpPolicy'

# rl-zoo's A2C Atari settings (16 envs, n_steps 5, ent 0.01, vf 0.25) with noisy heads
atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'NoisyCnnPolicy'
  n_envs: 16
  n_timesteps: !!float 1e7
  n_steps: 5
  ent_coef: 0.01
  vf_coef: 0.25

CartPole-v0:
  n_envs: 8
  n_timesteps: !!float 6e4
  policy: 'NoisyMlpPolicy'
  n_steps: 8
  learning_rate: !!float 9e-3
  use_rms_prop: False
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.001
  vf_coef: 1.0
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU, sigma_init=2.0)"

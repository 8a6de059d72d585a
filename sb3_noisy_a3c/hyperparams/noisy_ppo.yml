# NoisyPPO hyperparameters in rl-baselines3-zoo's format (rl-zoo's PPO settings, noisy heads).
default:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'NoisyMlpPolicy'

atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'NoisyCnnPolicy'
  n_envs: 8
  n_steps: 128
  n_epochs: 4
  batch_size: 256
  n_timesteps: !!float 1e7
  learning_rate: lin_2.5e-4
  clip_range: lin_0.1
  vf_coef: 0.5
  ent_coef: 0.01

CartPole-v0: &cartpole
  n_envs: 8
  n_timesteps: !!float 1e5
  policy: 'NoisyMlpPolicy'
  n_steps: 32
  batch_size: 256
  gae_lambda: 0.8
  gamma: 0.98
  n_epochs: 20
  ent_coef: 0.0
  learning_rate: lin_0.001
  clip_range: lin_0.2
  policy_kwargs: "dict(noise_init='kaiming')"  # measured with it (tests/test_learning.py); the default is deepmind

CartPole-v1: *cartpole

# The continuous-control handover (robot_envs/CupHandover-v1): 4 scenes (benchmarks/handover_rl.py runs them
# in their own processes). rl-zoo's PPO settings for small continuous-control tasks with noisy heads, not tuned.
# gamma 0.99: the agent's part ends at the grip, about 140 steps (7 s) into a fast approach, and the success
# follows some 50 steps later; at 0.98 two runs learned to keep away from the cup (docs/modules/control.md)
robot_envs/CupHandover-v1: &handover_v1
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: 'NoisyMlpPolicy'
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], noise_init='kaiming', log_std_init=-1.0)"

# robot_envs/CupHandover-v2 (a person's moving hand, cups in any pose, late and lossy perception): v1's settings,
# not tuned for v2
robot_envs/CupHandover-v2:
  <<: *handover_v1

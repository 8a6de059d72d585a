# NoisyA3C hyperparameters in rl-baselines3-zoo's format: blocks `default`, `atari`, then one per
# environment id. Used by `noisy-a3c train|compare` and, through `--conf-file`, by rl_zoo3.
# A block is the env's tuning; the variant comes from a preset (`--preset`, sb3_noisy_a3c/presets.py), which wins
# over a block's advantage, noise and update. The recommended preset is `noisy-gae-async` (the default candidate of
# `noisy-a3c compare`; docs/modules/presets.md); without `--preset`, `train` uses the block as it is.
default:
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'NoisyMlpPolicy'

# rl-zoo's A2C Atari settings (16 envs, n_steps 5, ent 0.01, vf 0.25, RMSpropTFLike) with noisy
# heads; 10M steps is the paper's scale. `noisy-a3c train` builds the C++ vector env with the same
# preprocessing as env_wrapper + frame_stack (which rl_zoo3 reads when it builds SB3's pipeline).
# Measured here: BreakoutNoFrameskip-v4, 2M steps, seed 0 (docs/benchmarks.md); not tuned.
# Advantages are not standardised: Atari's clipped, sparse rewards give tiny advantages, which a
# running scale blows up into noise: on Breakout the policy collapsed onto one action
# (entropy 1.38 -> 0.22) within 80k steps with "running", and stayed exploring without it.
# The presets set their own advantage (the GAE ones standardise): this is the default without a preset.
atari: &atari
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'NoisyCnnPolicy'
  n_envs: 16
  n_timesteps: !!float 1e7
  n_steps: 5
  gae_lambda: 0.95  # the Breakout run's (docs/benchmarks.md); the constructor's default is 1.0
  ent_coef: 0.01
  vf_coef: 0.25
  normalize_advantage: False
  policy_kwargs: "dict(optimizer_class=RMSpropTFLike, optimizer_kwargs=dict(eps=1e-5), noise_init='kaiming')"

# Tuned on seeds 0-15 (benchmarks use held-out seeds 100-104). A joint gradient clip couples the
# separate actor and critic networks (the critic's large gradients shrink the actor's step): at 0.5
# and 5 it learned slower, so it is effectively off here. Value-head noise also measured slower.
CartPole-v0: &cartpole
  n_envs: 16
  n_timesteps: !!float 1e5
  policy: 'NoisyMlpPolicy'
  n_steps: 8
  learning_rate: !!float 5e-3
  use_rms_prop: False
  gamma: 0.98
  gae_lambda: 0.95
  ent_coef: 0.01
  normalize_advantage: 'running'  # tuned with it (docs/benchmarks.md); the constructor's default is False
  vf_coef: 1.0
  max_grad_norm: 1000
  policy_kwargs: "dict(net_arch=[64, 64], noisy_value_net=False, noise_init='kaiming')"

# The CartPole-v0 settings; not tuned for v1's 500-step episodes
CartPole-v1:
  <<: *cartpole
  n_timesteps: !!float 3e5

# The rest of the benchmark suite (benchmarks/table3.py --budget medium): rl-zoo's A2C blocks with noisy heads,
# not tuned. LunarLander-v3: 8 envs, gamma 0.995, n_steps 5, linear learning rate from 8.3e-4, entropy 1e-5.
LunarLander-v3:
  n_envs: 8
  n_timesteps: !!float 2e5
  policy: 'NoisyMlpPolicy'
  gamma: 0.995
  n_steps: 5
  learning_rate: lin_0.00083
  ent_coef: 0.00001

# rl-zoo's A2C block, its `normalize: true` included (SB3's VecNormalize of the observations and rewards): the
# exploration test, where the reward is -1 a step until the car reaches the flag
MountainCar-v0:
  normalize: true
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'NoisyMlpPolicy'
  ent_coef: 0.0

# MinAtar (the `minatar` package, `pip install "sb3-noisy-a3c[bench]"`): 10x10 grids of C boolean channels.
# rl-zoo's A2C Atari settings, as the `atari` block (16 envs, n_steps 5, ent 0.01, vf 0.25, RMSpropTFLike), with
# MinAtar's small CNN (one 3x3 convolution, 16 filters, 128 units) as the features extractor; 5M steps is the
# MinAtar paper's budget. Not tuned.
minatar: &minatar
  n_envs: 16
  n_timesteps: !!float 5e6
  policy: 'NoisyCnnPolicy'
  ent_coef: 0.01
  vf_coef: 0.25
  policy_kwargs: "dict(features_extractor_class=MinAtarCNN, optimizer_class=RMSpropTFLike, optimizer_kwargs=dict(eps=1e-5))"
MinAtar/Asterix-v1: *minatar
MinAtar/Breakout-v1: *minatar
MinAtar/Freeway-v1: *minatar
MinAtar/Seaquest-v1: *minatar
MinAtar/SpaceInvaders-v1: *minatar

PongNoFrameskip-v4: *atari
BreakoutNoFrameskip-v4: *atari

# The cup handover of robot_envs (`import robot_envs` registers it): 4 scenes with the camera pipeline in the
# loop, one process each in benchmarks/handover_rl.py (SubprocVecEnv, about 75 env steps/s on 2 cores); the
# action is a direction flag per axis (MultiDiscrete [3, 3, 3]). gamma 0.9: the progress reward rates each
# tick's own command, so a short horizon carries the signal with little variance (0.98 with the earlier
# distance reward learned nothing in 37k steps). Learning rate, n_steps and net not tuned.
robot_envs/CupHandover-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'NoisyMlpPolicy'
  n_steps: 16
  learning_rate: !!float 1e-3
  use_rms_prop: False
  gamma: 0.9
  gae_lambda: 0.9
  ent_coef: 0.01
  normalize_advantage: 'running'  # trained with it (benchmarks/results/handover_rl); the constructor's default is False
  vf_coef: 0.5
  max_grad_norm: 1000
  policy_kwargs: "dict(net_arch=[64, 64], noisy_value_net=False, noise_init='kaiming')"

# The continuous-control handover (robot_envs/CupHandover-v1): the agent sets the gripper's velocity per servo
# axis (Box(-1, 1, (3,))), a Gaussian policy with noisy heads. The v0 block's scenes, rollout and network, gamma
# 0.99 for the longer credit of a velocity (a fast approach pays off at the grip, about 140 steps in; as
# NoisyPPO's block), the recommended preset's raw advantages. Two changes from the first settings, each measured
# on one seed first (docs/modules/control.md): the likelihood of the clipped action (clipped_gaussian: a mean
# past a bound no longer walks on; seed 1 collapsed without it) and the learning rate decayed to 0 (lin_0.001:
# with a constant 1e-3 the clipped seed 1 succeeded only while it learned). Seeds 0, 1 and 2 trained with both
# (benchmarks/results/handover_rl/v1_noisy_a3c_clipped_lin_s*): 98, 100 and 99 % greedy on the 100 on-cue seeds.
robot_envs/CupHandover-v1: &handover_v1
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: 'NoisyMlpPolicy'
  n_steps: 16
  learning_rate: lin_0.001
  use_rms_prop: False
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], noisy_value_net=False, noise_init='kaiming', log_std_init=-1.0, clipped_gaussian=True)"

# robot_envs/CupHandover-v2 (a person's moving hand, cups in any pose, late and lossy perception): v1's settings,
# not tuned for v2
robot_envs/CupHandover-v2:
  <<: *handover_v1

# DQN hyperparameters for MA-CDQL, rl-baselines3-zoo style.
# `default` applies to every setting; a setting's own entry overrides it (for a mixed run,
# `--setting setting1,setting2`, the entries are merged in that order). Override any key on
# the command line: `sb3-mun-train --setting setting1 --params learning_rate=1e-4`, or
# pass a copy of this file with --hyperparams.
#
# SB3 counts timesteps in transitions over all sub-envs: one vec step of n_envs copies of
# I UAVs is n_envs * I timesteps.
default:
  n_timesteps: 600000           # ~60 min with two runs side by side on 2 CPU cores (cpu arch)
  policy: CnnPolicy
  arch: cpu                     # cpu (16 ch, 1x2 blocks, 1x1 head) | paper (64 ch, 3x6 blocks)
  n_envs: 4                     # env copies; sub-envs = n_envs * n_uavs
  learning_rate: lin_3.5e-4     # Table I's 3.5e-4, decayed linearly to 0 over n_timesteps
                                # (a number keeps it constant)
  batch_size: 128               # Table I
  gamma: 0.95                   # Table I
  buffer_size: 50000            # transitions; 1e6 (SB3's default) would be ~3 GB
  learning_starts: 5000
  train_freq: 1                 # one update per vec step (n_envs * I transitions)
  gradient_steps: 1
  # Table I's "target update rate 1/10" read as a soft update with rate 0.1 after every
  # gradient step: tau = 0.1, target_update_interval = 1 (SB3 divides it by the number of
  # sub-envs, so 1 means every vec step, i.e. every gradient step).
  tau: 0.1
  target_update_interval: 1
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.1    # Table I epsilon
  exploration_fraction: 0.1     # of the run's timesteps, linear decay
  max_grad_norm: 10
  n_steps: 3                    # n-step returns (SB3 NStepReplayBuffer): faster credit
                                # for a move whose payoff comes a few steps later
  # Per-step paper rewards are 30-150; with gamma 0.95 Q would be ~1000 and the Huber loss
  # linear. 0.02 brings per-step rewards to ~1 and Q to ~20.
  reward_scale: 0.02
  episodes_per_ud: 1            # 1: a new UD every episode; the paper: 150
  train_uds_per_setting: 75     # training UDs per setting; the paper: 75 (its first 75 are
                                # always the paper's pool, so trS columns stay comparable)
  symmetry_augment: true        # replay samples seen under a random one of the square's
                                # 8 rotations/reflections (sb3_mun.policies.symmetry); false: SB3's buffer
  replay_obs_dtype: float16     # replay observations stored as float16 (sb3_mun.dqn.buffers): half
                                # the memory and checkpoint size; float32: SB3's storage
  policy_kwargs: {}
setting3:
  n_envs: 3                     # 5 UAVs: 15 sub-envs, about the same batch per step
general:                        # the broad UD stream (--setting general --method dqn)
  arch: local                   # the general policy's network (over the window of its UAV)
  n_envs: 1                     # one env copy per UAV count: 2+3+4+5+6 = 20 sub-envs
  n_uavs: [2, 3, 4, 5, 6]       # UAV counts, one env part each
  eval_every_s: 300             # wall seconds between validations on the stream's validation UDs
  n_val_uds: 100                # validation UDs (UAV counts in turn), scored over the best known

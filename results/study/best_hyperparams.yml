# the best trial's DQN hyperparameters (sb3-mun-train --optimize); use with --hyperparams
default:
  n_timesteps: 600000
  policy: CnnPolicy
  arch: cpu
  n_envs: 4
  learning_rate: lin_3.5e-4
  batch_size: 128
  gamma: 0.95
  buffer_size: 50000
  learning_starts: 5000
  train_freq: 1
  gradient_steps: 1
  tau: 0.1
  target_update_interval: 1
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.1
  exploration_fraction: 0.1
  max_grad_norm: 10
  n_steps: 3
  reward_scale: 0.02
  episodes_per_ud: 1
  train_uds_per_setting: 75
  symmetry_augment: true
  replay_obs_dtype: float16
  policy_kwargs: {}
setting3:
  n_envs: 3

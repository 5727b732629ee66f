# Teacher-guided training (DAgger) of the general policy, rl-baselines3-zoo style.
# `default` applies to every preset; a preset's own entry overrides it. Override any key on
# the command line: `sb3-mun-train --setting general --params learning_rate=5e-4`, or pass a
# copy of this file with --hyperparams. The keys are sb3_mun.imitation.config.ImitationConfig's
# fields (tests/test_general.py keeps this file's defaults equal to the dataclass's), plus `arch`.
default:
  arch: local                   # the general policy's network (sb3_mun.policies.ARCH_PRESETS)
  n_uavs: [2, 3, 4, 5, 6]       # UAV counts per km^2 of the training UDs (each UD: one, uniformly, times its area)
  grid_cells: [10]              # grid sizes (cells per side) of the training UDs (each UD: one, uniformly)
  max_minutes: 60               # wall-time budget of the whole run (labelling included); --max-minutes
  first_round_uds: 1500         # UDs of the roll-in round
  uds_per_round: 400            # fresh UDs of each DAgger round
  gradient_steps: 600           # minibatch updates after each round
  batch_size: 256
  learning_rate: 1.0e-3         # Adam's, decayed linearly in wall time to final_lr_fraction of it
  final_lr_fraction: 0.05
  weight_decay: 1.0e-5
  epsilon_rollin: 0.3           # random moves in the roll-in
  epsilon_rollout: 0.1          # random moves in the DAgger rollouts
  max_samples: 1500000          # size of the aggregated data set (oldest samples dropped)
  symmetry_augment: true        # each minibatch under a random symmetry of the square
  eval_every_s: 300             # wall seconds between validations
  n_val_uds: 100                # stream UDs of the validation set (UAV counts in turn)
  n_jobs: 2                     # processes for the teacher's placements; --n-jobs
  teacher_restarts: 5           # local-search descents of the teacher
  radio_maps: []                # city scenes to train on instead of grid_cells, under their radio maps at the
                                # run's altitude, users in streets (e.g. [etoile, florence]; --mun altitude_m=120)
general:
  grid_cells: [10, 15, 20]      # the paper's 1 km square, 1.5 km and 2 km ones (fleets of 2-6, 4-14 and 8-24 UAVs)
  teacher_restarts: 1           # the descent from greedy only: 5-10x faster on 21 x 21 with 24 UAVs, same placements there

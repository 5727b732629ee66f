settings:
- general
method: teacher
seed: 0
max_minutes: 70.0
arch: local
extractor:
  channels: 32
  layers: 1
  blocks: 3
  features_dim: 256
  head_channels: 16
reward_mode: heatmap
rb_model: full_load
init_model: models/general/best_model.zip
eval_pool: stream-val
hyperparams:
  arch: local
  n_uavs:
  - 2
  - 3
  - 4
  - 5
  - 6
  grid_cells:
  - 10
  - 15
  - 20
  max_minutes: 70.0
  first_round_uds: 300
  uds_per_round: 150
  gradient_steps: 200
  batch_size: 256
  learning_rate: 0.0005
  final_lr_fraction: 0.05
  weight_decay: 1.0e-05
  epsilon_rollin: 0.3
  epsilon_rollout: 0.1
  max_samples: 1500000
  symmetry_augment: true
  eval_every_s: 600
  n_val_uds: 60
  n_jobs: 1
  teacher_restarts: 1
  radio_maps:
  - etoile
  - florence
  - san_francisco
n_uavs:
- 2
- 3
- 4
- 5
- 6
ud_stream: sb3_mun.uds.stream.sample_stream_ud
mun:
  grid_cells: 10
  cell_m: 100.0
  n_uavs: 6
  altitude_m: 120
  aperture_deg: 60.0
  carrier_mhz: 2000.0
  eta_db: 1.0
  tx_psd_dbm_hz: -49.5
  noise_psd_dbm_hz: -174.0
  rb_bandwidth_hz: 180000.0
  n_rb: 20
  r_min_bps: 250000.0
  rb_model: full_load
  channel: paper
  channel_env: null
  channel_form: expected
  shadowing_db: 0.0
  channel_seed: 0
  radio_map: null
  radio_map_users: streets
  indoor_loss_db: 11.8
  hotspot_sizes:
  - 15
  - 35
  - 40
  n_scattered: 10
  hotspot_std_m: 320.0
  hotspot_min_sep_m: 250.0
  hotspot_margin_m: 150.0
  ud_family: paper_hotspots
  heatmap_n: null
  coh_r_m: 100.0
  broad_r: 5
  heatmap_iters: 3
  episode_steps: null
  observation: local
  local_radius: 10
  coarse_cells: 3
  alpha1: 1.0
  alpha2: 0.5
  alpha3: 1.0
  d_p: 3.0
  reward_mode: heatmap
versions:
  python: 3.11.7
  torch: 2.13.0+cpu
  stable_baselines3: 2.9.2
  supersuit: 3.11.0
  numpy: 2.4.6

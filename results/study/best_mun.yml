# the best trial's MUNConfig fields; use with --mun runs/studies/reward_20k/best_mun.yml
alpha1: 0.10345862230335601
alpha2: 0.1023140914261561
alpha3: 0.5887520292785079
d_p: 0.009802249551589703

"""Training experiments: one manager for every run, its callbacks, seed sweeps and Optuna studies."""

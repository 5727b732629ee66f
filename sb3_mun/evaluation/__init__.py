"""Evaluation: loading models with their configs, rollouts, the cells and the loop of
``evaluate.py``, its reports and figures, the UD benchmark, statistics over seeds and the
expected episodes of the shipped models."""

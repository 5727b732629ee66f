"""Command-line programs: ``sb3-mun-train`` (:mod:`sb3_mun.cli.train`) and ``sb3-mun-evaluate``
(:mod:`sb3_mun.cli.evaluate`); the repository's ``train.py`` and ``evaluate.py`` call them."""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's default-showing help, each default said once.

    A help text that already says its default (``"default: hyperparams n_timesteps"``) is
    left as written; ``(default: ...)`` is appended to the others, except where the default is
    ``None`` (the help says what happens then) or a switch's ``False``.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is None or action.default is False:
            return text
        return super()._get_help_string(action)

"""Test helpers users can import, like ``pettingzoo.test``: the literal pure-Python MUN model
(:mod:`~sb3_mun.testing.literal_model`)."""

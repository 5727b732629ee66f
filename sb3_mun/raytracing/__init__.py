"""Ray-traced radio maps made with Sionna RT (an optional extra, ``pip install .[raytracing]``):
the tables :mod:`sb3_mun.core.radio_map` reads (:mod:`sb3_mun.raytracing.tables`)."""

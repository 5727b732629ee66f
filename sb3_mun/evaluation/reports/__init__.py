"""An evaluation's outputs: results files and the Table II text (:mod:`.results`) and the
figures (:mod:`.figures`). The docs' generated tables are :mod:`sb3_mun.evaluation.tables`."""

"""Teacher-guided training: DAgger on the shared Q-network (:mod:`~sb3_mun.imitation.dagger`)."""

"""User distributions (UDs), with numpy only: the paper's seeded pools, the UD families, the
broad training stream and the UD benchmark's pools."""

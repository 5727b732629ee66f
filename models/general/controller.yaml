# The controller shipped with this network (sb3_mun.evaluation.controller): the network flies
# the first network_fraction of an episode's moves (after the start and after every fleet
# event of a mission), then one best-response sweep per move until the episode ends.
refinement: best_response
network_fraction: 0.5
reach: 3
shortlist: 4
rotate: 8

# The controller shipped with this network (sb3_mun.evaluation.controller): the network flies
# the first network_fraction of an episode's moves after a start from intersections that are
# not a planned placement; from a deployed start and after every fleet event of a mission, and
# after the network's moves, one best-response sweep per move until the episode ends
# (network_after chosen on validation missions: scripts/select_network_after.py).
refinement: best_response
network_fraction: 0.5
network_after: [start]
reach: 3
shortlist: 4
rotate: 8

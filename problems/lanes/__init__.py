"""Lane assignment and action labelling of vehicle trajectories (thesis chapter 2): lane
maps, a synthetic urban generator, the lane-graph HMM as a problem family, Viterbi, and the
actions read off the decoded lanes."""

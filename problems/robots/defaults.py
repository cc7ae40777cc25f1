"""The robots family's solve defaults, in a module light enough for ``qvision --help``."""

# The default solve (identify's window="auto"): windows of 500 frames with 150 of look-ahead
# (they close a field-centre team's 5000-frame game that SCIP cannot prove whole in 120 s),
# then the whole game warm-started from their answer, all within AUTO_BUDGET seconds.
AUTO_BUDGET = 60.0
AUTO_WINDOW, AUTO_OVERLAP = 500, 150
AUTO_WINDOW_SHARE = 0.5  # of the budget, at most, for the windows
SOLVER_SETUP_SECONDS = 3.0  # a whole 5000-frame game's model and presolve, outside SCIP's time limit

# The price of cutting a tracklet between two robots (split solving, eq. 5.1 units): the
# lowest that lowered MPIR by more than 0.5 on none of 35 development games (41-45, 50-69,
# 900-904, 930-934; 1500 frames, tracker-made tracklets, every kind) among 0.1, 0.15, 0.2,
# 0.3. At 0.1 (the first choice, on 41-45 alone) four games lost up to 9.7: in this model
# a long tracklet weighs no more than a short one, so a cut that buys 0.01 of energy can
# move hundreds of boxes. At 0.2: +0.33 on average, +11.1 and +0.5 on two games, no loss;
# 0.15: +0.46, worst -0.68; 0.3 cut nothing.
CUT_COST = 0.2
# With split=True, the default solve first answers the uncut program within this share of
# the budget, then the cut program from that answer with the time left.
SPLIT_UNCUT_SHARE = 0.5

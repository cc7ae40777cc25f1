"""The robots family's solve defaults, in a module light enough for ``qvision --help``."""

# The default solve (identify's window="auto"): windows of 500 frames with 150 of look-ahead
# (they close a field-centre team's 5000-frame game that SCIP cannot prove whole in 120 s),
# then the whole game warm-started from their answer, all within AUTO_BUDGET seconds.
AUTO_BUDGET = 60.0
AUTO_WINDOW, AUTO_OVERLAP = 500, 150
AUTO_WINDOW_SHARE = 0.5  # of the budget, at most, for the windows
SOLVER_SETUP_SECONDS = 3.0  # a whole 5000-frame game's model and presolve, outside SCIP's time limit

# The price of cutting a tracklet between two robots (split solving, eq. (measured:
# docs/guide/defaults.md)
CUT_COST = 0.2
# With split=True, the default solve first answers the uncut program within this share of
# the budget, then the cut program from that answer with the time left.
SPLIT_UNCUT_SHARE = 0.5

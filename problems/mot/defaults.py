"""The tracking family's defaults and choices, in one light module: the CLI's ``--help``
reads them without loading the solvers, the similarity models or scipy."""

from qvision.params import Choice

__all__ = ["DEFAULT_MAX_GAP", "DEFAULT_WINDOW", "DEFAULT_MAX_PART", "DEFAULT_MAX_AGE",
           "DEFAULT_MIN_SCORE", "FILLED_CONF", "BASELINE", "DETECTIONS", "MAX_GAP", "MAX_TRACKS",
           "MAX_GENERATED_FRAMES", "MAX_GENERATED_DETECTIONS", "DEFAULT_HORIZON", "HIGH_MISS_HORIZON",
           "DEFAULT_HORIZON_CHOICE", "MAX_HORIZON",
           "DEFAULT_SMOOTH", "MAX_SMOOTH", "DEFAULT_BETA", "DEFAULT_SOLVER", "DEFAULT_MOTION_WEIGHT",
           "AUTO_MOTION_MISSED", "AUTO_MOTION_WEIGHT"]

# Δf_max everywhere in the family (problem, windowed tracking, CLI). On the development
# matrix (benchmarks/robustness.py) 5 gave the same mean IDF1 margin over the best peer as 3
# (+3.7) and a better worst cell (-4.4 against -4.9; doubled boxes +3.4 against -4.9), but
# took 3.7 times as long (3380 s against 925 s over the matrix): longer gaps are left to
# re-identification by motion (:mod:`.reconnect`).
DEFAULT_MAX_GAP = 3

# The thesis' objective per false positive (a small reward), and the solver of every window.
DEFAULT_BETA = -0.1
DEFAULT_SOLVER = "scip"

# Frames per window. Windows are solved as their independent parts (:mod:`.components`),
# which stay small as windows grow, so the length is set by accuracy: on the development
# sets (synthetic walkers seeds 100-103, TUD-Campus) windows of 30 frames gave mean IDF1
# 82.3 on walkers against 80.8 at 10 and 81.4 at 20, and 62.7 against 62.2 on TUD-Campus
# tracker output; a window as long as the sequence lost (81.2, Campus noisy 87.0 vs 90.9).
DEFAULT_WINDOW = 30

# Detections of a window's largest part above which the window is halved (``track``).
# SCIP's time per part grows steeply with its size (at most 0.2 s up to 44 detections and
# 7 s at 86 on TUD-Campus noisy and walkers; more in dense crowds). On the development
# matrix (benchmarks/robustness.py) 20 gave mean IDF1 89.6 with the parts of a 20-person
# crowd solved in 19.5 s, where 30 took 46.7 s at the same IDF1; 15 took 8 s but lost
# 7 IDF1 in the "misses 35 %, constant, FP near" cell.
DEFAULT_MAX_PART = 20

# Confidence written on a filled box, so a reader can tell it from a detection (−1 is
# MOTChallenge's "no score" and appears on real detections, so it cannot be the mark).
FILLED_CONF = -2.0

BASELINE = Choice(None, ("motion", "hungarian"), doc="a classical tracker instead of the QUBO one")
DETECTIONS = Choice("test", ("test", "gt-noise"), doc="where the sample's detections come from")
DEFAULT_MAX_AGE = 10  # the classical trackers' own default, independent of --max-gap
# Frames a person may go unseen and still be re-identified by motion (:mod:`.reconnect`):
# an occlusion behind a group lasts up to a few seconds at 25 fps. On the development
# inputs, 50 joined more wrong pairs than right ones after gaps of over 40 frames (someone
# standing near where another stood 45 frames before); 40, with reconnect's tolerance base
# 0.3, took the development crowds' worst sequence from -8.1 to -2.8 IDF1 against the best
# peer (mean +2.3 -> +3.4).
DEFAULT_HORIZON = 40
# ... and 30 where the detector misses so often that the motion tracks lack more than
# AUTO_MOTION_MISSED of their frames (the option's default, "auto": :func:`.motion.auto_horizon`).
# A person missed independently 40 % of the time stays unseen for 30 frames with
# probability 1e-12, so a longer gap there is more likely someone leaving and someone else
# arriving: on the development inputs, of the re-identification joins over 20 frames, none
# of 10 was right under 40 % independent misses (3 of 5 under "everything", whose bursts
# hide people for real). Replayed on the development matrix, crowds 7300-7311 and 7800-7823
# (issue 24, ninth round), 30 kept the matrix (+5.37 over the best peer) and crowds
# 7300-7311 (+3.67) and raised 7800-7823 from +3.49 to +3.77 (runs behind by more than 2:
# 7 -> 6); 25 and 20 raised them more (+3.91, +3.98) but lowered crowds 7300-7311 to +3.57
# (a pavement of 12 under 40 % misses: 92.4 -> 90.0 at 25). Held out, TUD-Stadtmitte and
# crowds 7400-7411 did not move (benchmarks/robustness.py, crowds.py).
HIGH_MISS_HORIZON = 30
DEFAULT_HORIZON_CHOICE = "auto"
# Pairs scored below this are left out of the problem (no coupling): the similarity rules
# them out (p < 0.05), and a pair only shares a track through its attraction to others.
# On TUD-Campus windows this cut SCIP's time 2-3x at the same IDF1 on noisy ground truth.
DEFAULT_MIN_SCORE = -0.9

# Frames either side of a box that the line it is replaced by is fitted on
# (:mod:`.smoothing`). On four cells of the development matrix (benchmarks/robustness.py)
# 2, 4, 6 and 10 gave jitter 10 % 90.8-90.9 IDF1 against 87.0 unsmoothed, base 96.9-97.0
# against 96.8, TUD-Campus tracker output 62.8 (2, 4) or 63.1 (6, 10); on the whole matrix
# 4 raised the mean margin over the best peer from +4.30 to +4.62 and the worst cell from
# -6.7 to -2.75, with no cell down.
DEFAULT_SMOOTH = 4

# Weight of the motion tracker's tracks in every pair score (:func:`.motion.blend_motion`)
# when it is given. On the development matrix and crowds 7300-7311 (qvision minus the best
# peer of each input, mean over inputs) 0 gave matrix mean +3.99 / worst cell -1.9
# (doubled boxes) and crowds mean +0.3 / worst -18.0; 0.3 gave +3.94 / -2.0 (jitter 10 %)
# and +2.3 / -19.2, behind by more than 2 on 3 crowd runs instead of 6 (a pavement of 12
# under 40 % misses -18.0 -> +3.6); 0.5 gave +4.04 / -5.1; unscaled by the match margins,
# 0.3 lost 6.8 under jitter 10 %. Held out, 0.3 everywhere lost what it gained:
# TUD-Stadtmitte base 93.0 -> 86.9 IDF1, miss 40 % 75.4 -> 74.4 (benchmarks/robustness.py).
DEFAULT_MOTION_WEIGHT = "auto"  # the weight follows the detector's miss rate (below); None means the same

# ... so by default the weight follows the miss rate the motion tracks see
# (:func:`.motion.auto_motion_weight`): 0 up to AUTO_MOTION_MISSED, AUTO_MOTION_WEIGHT
# above, unscaled by the match margins. Chosen on the same development inputs (issue 24,
# sixth round; every input's missed share measured, weights 0, 0.15, 0.3, 0.5 run on all,
# unscaled 0.3 and 0.5 on those above 0.15): the shares fall in two groups, up to 0.26
# (misses up to 25 %, bursts, the rest) and from 0.30 (misses 35-40 %, "everything"), and
# the threshold sits between them. Against weight 0 everywhere: matrix mean +4.82 -> +4.65,
# worst cell -1.48 either way; crowds mean +0.32 -> +2.32, worst -18.0 -> -8.1, behind by
# more than 2 on 3 runs instead of 6. Scaled by the margins above the threshold: crowds
# worst -19.2; unscaled 0.5: crowds mean +2.81, matrix worst cell -1.48, mean +4.50.
AUTO_MOTION_MISSED = 0.28
AUTO_MOTION_WEIGHT = 0.3

# Budgets on the size knobs (the CLI's and the generator's): beyond them a window is
# millions of couplings, not a tracking problem.
MAX_GAP = 1000
MAX_TRACKS = 1000
MAX_HORIZON = 100_000
MAX_SMOOTH = 10_000
MAX_GENERATED_FRAMES = 10_000
MAX_GENERATED_DETECTIONS = 1000

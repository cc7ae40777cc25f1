"""Train the shipped referee recogniser and fit the shipped fusion model.

    python benchmarks/train_referee.py        (about 12 minutes on 2 cores)

Writes ``problems/referee/data/recogniser.npz``, ``recogniser.md`` (its model card) and
``fusion.json``. What each was fitted on, so nothing reported as held out was seen:

* recogniser: the thesis' best mix (SYN easy + CK front + CK game, Table 3.1): the
  ``synthetic`` domain's easy views, ``studio`` and ``game``, generator seed 1, 24 repeats
  (6, Table 3.1's setting, gave 71 % on development `real` samples against 78 %);
  validation on the last two performers of each domain (other people), early stopping on
  its loss. ``real`` is never used.
* fusion: the stream model (switching probabilities) counted on, and the reliability and
  posterior temperature fitted on, development streams 200–259 (5 robots, 60 s).

Held-out figures (benchmarks/referee.py) use real-domain seeds from 5000 and streams from
9000 on, used for nothing else.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from qvision.files import write_text_atomic
from qvision.problems.referee.fusion import FusionSettings, fit_fusion, fit_temperature
from qvision.problems.referee.generator import RefereeSamples, generate_domain
from qvision.problems.referee.recogniser import TrainingSettings, train
from qvision.problems.referee.streams import generate_stream, observe, step_truth

DATA = Path(__file__).resolve().parents[1] / "problems" / "referee" / "data"
TRAIN_SEED, REPEATS, VALIDATION_PEOPLE = 1, 24, 2
EPOCHS = 100
FUSION_STREAMS = range(200, 260)


def training_data() -> tuple[RefereeSamples, RefereeSamples]:
    parts = [generate_domain(d, seed=TRAIN_SEED, repeats=REPEATS) for d in ("synthetic", "studio", "game")]
    data = RefereeSamples.concatenate(parts)
    held = {p for part in parts for p in sorted(set(part.performer.tolist()))[-VALIDATION_PEOPLE:]}
    validation = np.isin(data.performer, sorted(held))
    synthetic_hard = (data.domain == "synthetic") & data.hard
    return data.subset(~validation & ~synthetic_hard), data.subset(validation)


MODEL_CARD = """# The shipped referee recogniser

A per-frame encoder of normalised COCO keypoints (two dense layers of 64), a GRU of 64
units and two dense layers with dropout 0.3 (thesis 3.3, keypoints in MobileNet's place);
{parameters:,} parameters. Trained by `benchmarks/train_referee.py`: Adam 5e-4, plateau
schedule, at most {epochs} epochs, early stopping after 15 without a better validation loss,
15-frame windows from a random start, every sample also mirrored.

- Training data: generator seed {seed}, {repeats} repeats of every class per performer:
  `synthetic` easy views, `studio` and `game` ({train} samples).
- Validation: the last {people} performers of each domain ({validation} samples, other
  people); best epoch {best_epoch}, loss {loss:.3f}, accuracy {accuracy:.3f}.
- Never seen: the `real` domain (its people, its harsher detector).
- Inputs: 15 frames of 17 keypoints (x, y pixels of a 640 x 480 image, confidence; 0 for
  a joint not seen). Outputs: 14 class probabilities (`qvision.problems.referee.SIGNALS`).
- Limits: keypoints from a generator, not from images; a window of a held kick-in pose
  cannot tell kick-in from the dynamic "player pushing" of that side (the fusion's grammar
  decides those by the push before the pose).
"""


def main() -> int:
    training, validation = training_data()
    recogniser = train(training, validation, TrainingSettings(epochs=EPOCHS), progress="--progress" in sys.argv)
    recogniser.save(DATA / "recogniser.npz")
    history = recogniser.info["history"]
    best = min(history, key=lambda h: h["validation_loss"])
    write_text_atomic(DATA / "recogniser.md", MODEL_CARD.format(
        parameters=sum(int(np.prod(v.shape)) for v in recogniser.state.values()), epochs=EPOCHS, seed=TRAIN_SEED,
        repeats=REPEATS, train=len(training), people=VALIDATION_PEOPLE, validation=len(validation),
        best_epoch=best["epoch"], loss=best["validation_loss"], accuracy=best["validation_accuracy"]))
    streams = []
    for seed in FUSION_STREAMS:
        stream = generate_stream(seed, robots=5, seconds=60)
        evidence = observe(stream, recogniser)
        streams.append((evidence.probabilities, evidence.viewpoints, step_truth(stream.labels)))
    settings = FusionSettings.fit([labels for *_, labels in streams])
    reliability = fit_fusion(streams)
    temperature = fit_temperature(streams, reliability, settings)
    fusion = {"theta": list(reliability.theta), "settings": dict(settings.__dict__), "temperature": temperature,
              "fitted_on": f"streams {FUSION_STREAMS.start}-{FUSION_STREAMS.stop - 1}, 5 robots, 60 s, "
                           "seen by the shipped recogniser"}
    write_text_atomic(DATA / "fusion.json", json.dumps(fusion, indent=1) + "\n")
    print(f"recogniser: validation accuracy {best['validation_accuracy']:.3f} (epoch {best['epoch']}); "
          f"fusion: theta {np.round(reliability.theta, 3).tolist()}, temperature {temperature:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

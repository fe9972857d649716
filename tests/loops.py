"""The paper's PD gains and the three design loops, shared by the learning tests."""

from __future__ import annotations

import numpy as np

from ilccf_cli.learning import sampled_data_loop, surrogate_loop, zoh_loop

KP = np.array([185.0, 210.0, 160.0, 420.0, 14500.0, 290000.0])
KD = np.array([1.0, 2.0, 1.5, 0.7, 55.0, 250.0])
TS = 1e-3
LOOPS = {
    "zoh": lambda: zoh_loop(KP, KD, TS),
    "sampled-data": lambda: sampled_data_loop(KP, KD, TS),
    "surrogate": lambda: surrogate_loop(zoh_loop(KP, KD, TS)),
}

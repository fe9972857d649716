"""Learning core: closed-loop models, lifted learning matrices and online learners (SPEC §1, §3).

Pure numpy/scipy: arrays and frozen loops in, arrays out. Signals are shaped (samples,
components); the lifted index convention is written in :mod:`ilccf_cli.learning._lifted`.
"""

from ilccf_cli.learning._analysis import (
    JointLearning,
    LiftedFigures,
    Operator,
    Rational,
    ZeroPhase,
    bands_above,
    inverse_series,
    learning_filter,
    lifted_figures,
    loop_filter,
    markov_sequence,
)
from ilccf_cli.learning._lifted import (
    error_transition,
    lifted_gains,
    lifted_markov,
    right_inverse,
)
from ilccf_cli.learning._loops import (
    DiscreteLoop,
    continuous_loop,
    discrete_zeros,
    joint_transfer,
    natural_frequency_damping,
    sampled_data_loop,
    surrogate_loop,
    zoh_loop,
)
from ilccf_cli.learning._online import StateSpaceLearner, TruncatedLearner

__all__ = [
    "DiscreteLoop",
    "JointLearning",
    "LiftedFigures",
    "Operator",
    "Rational",
    "ZeroPhase",
    "bands_above",
    "inverse_series",
    "learning_filter",
    "lifted_figures",
    "loop_filter",
    "markov_sequence",
    "StateSpaceLearner",
    "TruncatedLearner",
    "continuous_loop",
    "discrete_zeros",
    "error_transition",
    "joint_transfer",
    "lifted_gains",
    "lifted_markov",
    "natural_frequency_damping",
    "right_inverse",
    "sampled_data_loop",
    "surrogate_loop",
    "zoh_loop",
]

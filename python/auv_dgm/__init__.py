"""auv_dgm: optimal AUV motion planning in ocean disturbances with the Deep Galerkin Method.

The Rust engine of the ``auv-dgm`` command line, from Python: numpy arrays in and out
(float64), the same numbers as the command line.

>>> import auv_dgm
>>> model = auv_dgm.load("models/best_swirl.safetensors")
>>> states = auv_dgm.sample_states(100, seed=7)
>>> theta = model.control(0.0, states)            # the DGM control, shape (100,)
>>> result = auv_dgm.evaluate(model, states)      # the paper's Tables 1 and 2, as a dict
"""

from ._auv_dgm import (
    Model,
    __version__,
    baseline_rollout,
    evaluate,
    load,
    optimal,
    read_states,
    resume,
    sample_states,
    set_threads,
    train,
)

__all__ = [
    "Model",
    "__version__",
    "baseline_rollout",
    "evaluate",
    "load",
    "optimal",
    "read_states",
    "resume",
    "sample_states",
    "set_threads",
    "train",
]

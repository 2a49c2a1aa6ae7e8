"""mfp: Multiple Futures Prediction (Tang & Salakhutdinov, NeurIPS 2019) inference.

For every agent of a scene, a mixture of K futures: a probability per latent mode and, per mode,
a Gaussian path, rolled out interactively, with exact likelihoods and hypothetical ("what if
this agent drives this plan") rollouts. The engine is Rust (mfp-core); every computation
releases the GIL.

    >>> import numpy as np, mfp
    >>> model = mfp.Model.random({"hist_steps": 4, "fut_steps": 5, "modes": 2}, seed=0)
    >>> hist = np.zeros((3, 4, 2)); hist[:, :, 0] = np.arange(4); hist[:, :, 1] = [[0], [3], [6]]
    >>> pred = model.predict(hist)
    >>> pred.means.shape
    (3, 2, 5, 2)

`mfp.replay(log)` runs the command line's replay of an MCAP log and returns its scores;
`mfp.fleet` (optional extra, Ray) replays a whole directory of logs on a cluster.
"""

from ._mfp import (
    CORE_VERSION,
    Model,
    ModelError,
    Prediction,
    SceneMemory,
    __version__,
    has_default_model,
    list_models,
    random_model_bytes,
    rasterize,
    replay,
)

__all__ = [
    "CORE_VERSION",
    "Model",
    "ModelError",
    "Prediction",
    "SceneMemory",
    "__version__",
    "has_default_model",
    "list_models",
    "random_model_bytes",
    "rasterize",
    "replay",
]

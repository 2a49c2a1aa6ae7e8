"""PyTorch side of the mfp engine: reference-layout MFP network, export and parity fixtures."""

from .reference import (  # noqa: F401
    HEADING_EPS,
    MFPNet,
    ROLLOUT_KINDS,
    SceneEncoding,
    estimate_headings,
    exact_step_loglik,
    params_from_config,
    neighbours_to_csr,
    resolve_params,
    rotation_matrices,
    world_gaussians,
)

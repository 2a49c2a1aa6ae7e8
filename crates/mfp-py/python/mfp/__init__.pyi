"""Type stubs of the `mfp` package (native module `mfp._mfp`)."""

from os import PathLike
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
CORE_VERSION: str

ArrayLike = npt.ArrayLike
Rollout = Literal["interactive", "independent"]
Neighbors = Optional[Sequence[Sequence[int]]]
Given = Optional[Mapping[int, ArrayLike]]
Scene = Union[ArrayLike, Mapping[str, Any]]

class ModelError(ValueError):
    """A model file or model bytes that cannot be used (a subclass of ValueError)."""

class Prediction:
    """A mixture of K Gaussian futures per agent, in the world frame."""

    @property
    def mode_probs(self) -> npt.NDArray[np.float64]:
        """[N, K] probability of each latent mode per agent (rows sum to 1)."""
    @property
    def means(self) -> npt.NDArray[np.float64]:
        """[N, K, T, 2] world-frame mean positions."""
    @property
    def covs(self) -> npt.NDArray[np.float64]:
        """[N, K, T, 2, 2] world-frame position covariances."""
    @property
    def fixed(self) -> npt.NDArray[np.bool_]:
        """[N] True for agents that followed a `given` plan."""
    @property
    def n_agents(self) -> int: ...
    @property
    def modes(self) -> int: ...
    @property
    def fut_steps(self) -> int: ...
    @property
    def rollout(self) -> Rollout: ...
    def sample(self, num: int, seed: Optional[int] = None) -> npt.NDArray[np.float64]:
        """[num, N, T, 2] joint samples; deterministic for an integer seed."""
    def hdr_level(
        self,
        truth: npt.ArrayLike,
        step: Optional[int] = None,
        samples: int = 1000,
        seed: Optional[int] = None,
    ) -> npt.NDArray[np.float64]:
        """Highest-density-region level P(p(X) > p(y)) of true positions under each agent's
        step marginal (inside the q-region iff level < q). truth [N, 2] at `step` → [N], or
        [N, T, 2] with step=None → [N, T]. Seeded Monte Carlo (standard error <=
        0.5/sqrt(samples)); NaN for fixed agents."""

class Model:
    """A loaded MFP network; immutable and thread-safe."""

    @staticmethod
    def load(path: Union[str, "PathLike[str]"]) -> "Model":
        """Load a model file; OSError if unreadable, ModelError if invalid."""
    @staticmethod
    def from_bytes(data: Union[bytes, bytearray, memoryview]) -> "Model":
        """Parse a model file held in memory; ModelError if invalid."""
    @staticmethod
    def random(config: Optional[Dict[str, Any]] = None, seed: int = 0) -> "Model":
        """Seeded random weights for `config` (partial dicts fill in the reference values);
        ValueError for an invalid config or one of more than 2**25 weights."""
    @staticmethod
    def default() -> "Model":
        """The model bundled in this build; RuntimeError if there is none."""
    @staticmethod
    def from_name(name: str) -> "Model":
        """A shipped model by name ("eth_ucy_hotel"; `list_models()` lists them): the file
        <name>.safetensors in $MFP_WEIGHTS, ./weights or the weights/ of the repository this
        package was built from ("default" also the bundled one); ValueError for an unknown
        name, listing the known ones."""
    @property
    def card(self) -> Optional[str]:
        """The model card (markdown: data, protocol, config, training, licence, scores) of a
        shipped model, found by hash in weights/README.md; None for other models."""
    @property
    def config(self) -> Dict[str, Any]:
        """The config (docs/model-format.md) as a dict; `prior` ("none", "constant_velocity" or
        "constant_turn_rate"), `prior_fit_steps`, `prior_turn_steps` and `prior_turn_decay` are
        always present, though files omit the fit without a prior, the turn steps without
        "constant_turn_rate" and the decay when it is 1; so are
        `history_input` ("position" or "displacement"), `displacement_mean` and `displacement_std`."""
    @property
    def name(self) -> str: ...
    @property
    def hash(self) -> str: ...
    def with_weight_precision(self, precision: str) -> "Model":
        """A new model whose weight matrices are stored as "f16" or "bf16" (f32 arithmetic;
        about half the weight bytes each product reads; faster where weight traffic bounds the
        time, e.g. one agent) or "f32"; ValueError for another name."""
    @property
    def weight_precision(self) -> str:
        """How the weight matrices are stored: "f32" (as loaded), "f16" or "bf16"."""
    @property
    def modes(self) -> int: ...
    @property
    def hist_steps(self) -> int: ...
    @property
    def fut_steps(self) -> int: ...
    @property
    def dt(self) -> float: ...
    def predict(
        self,
        histories: ArrayLike,
        neighbors: Neighbors = None,
        rollout: Rollout = "interactive",
        given: Given = None,
        headings: Optional[ArrayLike] = None,
        threads: Optional[int] = None,
        context: Optional[ArrayLike] = None,
        dt: Optional[float] = None,
        pad: bool = False,
        memory: Optional["SceneMemory"] = None,
    ) -> Prediction:
        """Predict every agent's mixture of futures; histories [N, hist_steps, 2].

        headings: [N] radians, may be omitted: "translate" models ignore them, "rotate" models
        (every shipped one) then use each agent's direction of motion (+x when it has not moved).
        threads: None or 0 = all cores (rayon's pool), 1 = the calling thread only, N >= 2
        (at most 1024) = a pool of N threads shared by the calls asking for N; same numbers for
        every count.
        dt: the histories' time step (s); ValueError unless it equals the model's `dt`.
        pad: True accepts short histories (a sequence of [h, 2], 1 <= h <= hist_steps, lengths
        may differ), lengthened by repeating the oldest position (as `mfp-cli replay --pad`).
        context: [N, 3, context_height, context_width] crops (uint8 or float, raw 0..255),
        required by use_context models (see `rasterize`).
        memory: the place's SceneMemory, read by scene_flow models (ValueError for others).

        ValueError for malformed input; ModelError if the network overflows to non-finite
        values (a model file with absurd weights)."""
    def predict_many(
        self, scenes: Sequence[Scene], rollout: Rollout = "interactive"
    ) -> List[Prediction]:
        """Predict many scenes in parallel (rayon, GIL released). A scene is a histories array or
        a dict of `predict`'s arguments: histories, neighbors, headings, given, context, memory."""
    # --- planning (issue 16) ---
    def score_plans(
        self,
        histories: ArrayLike,
        ego: int,
        plans: ArrayLike,
        neighbors: Neighbors = None,
        headings: Optional[ArrayLike] = None,
        radius: float = 3.0,
        samples: int = 2000,
        seed: int = 0,
        context: Optional[ArrayLike] = None,
    ) -> List[Dict[str, Any]]:
        """Score candidate plans [P, fut_steps, 2] of agent `ego` by hypothetical rollouts: per
        plan (input order) a dict with rank, log_likelihood, p_within (+ _lower/_upper bounds),
        p_within_agent [N], riskiest_agent, expected_min_distance (+ _se), p_within_sampled
        (+ _se: the same probability from those draws, whole correlated paths), mode_posterior [K]
        and prediction (the others' reactions)."""
    # --- end planning ---
    def log_likelihood(
        self,
        histories: ArrayLike,
        futures: ArrayLike,
        neighbors: Neighbors = None,
        headings: Optional[ArrayLike] = None,
        context: Optional[ArrayLike] = None,
        memory: Optional["SceneMemory"] = None,
    ) -> npt.NDArray[np.float64]:
        """[N] exact trajectory log-likelihood (nats) of futures [N, fut_steps, 2], each within
        1e5 of its agent's current position."""
    def marginal_log_density(
        self,
        histories: ArrayLike,
        futures: ArrayLike,
        neighbors: Neighbors = None,
        headings: Optional[ArrayLike] = None,
        context: Optional[ArrayLike] = None,
        memory: Optional["SceneMemory"] = None,
    ) -> npt.NDArray[np.float64]:
        """[N, T] per-horizon marginal log-density (nats)."""
    def mode_posterior(
        self,
        histories: ArrayLike,
        futures: ArrayLike,
        neighbors: Neighbors = None,
        headings: Optional[ArrayLike] = None,
        context: Optional[ArrayLike] = None,
        memory: Optional["SceneMemory"] = None,
    ) -> npt.NDArray[np.float64]:
        """[N, K] posterior over modes given the whole future."""
    def conditional_log_likelihood(
        self,
        histories: ArrayLike,
        futures: ArrayLike,
        given: Given,
        neighbors: Neighbors = None,
        headings: Optional[ArrayLike] = None,
        context: Optional[ArrayLike] = None,
        memory: Optional["SceneMemory"] = None,
    ) -> npt.NDArray[np.float64]:
        """[N] log-likelihood of the others' futures given the plans (paper Eq. 6); NaN for given agents."""

class SceneMemory:
    """What a place has seen move, for models with the scene_flow prior: at most `capacity`
    samples of the model's memory_seconds (the oldest go first)."""
    def __init__(self, model: Model, capacity: int = 65536) -> None: ...
    def observe(self, positions: ArrayLike, velocities: ArrayLike, times: Union[float, ArrayLike]) -> None:
        """Remember [M, 2] world positions with their displacement over the last model step
        [M, 2] at `times` (seconds, a number or [M]); slower than min_speed is skipped, older
        than memory_seconds before the newest sample forgotten."""
    def clear(self) -> None: ...
    def __len__(self) -> int: ...
    @property
    def capacity(self) -> int: ...
    @property
    def params(self) -> Dict[str, float]: ...

def random_model_bytes(config: Optional[Dict[str, Any]] = None, seed: int = 0) -> bytes:
    """Bytes of a model file with seeded random weights."""

def has_default_model() -> bool:
    """Whether Model.default() works in this build."""

def list_models() -> List[str]:
    """The names Model.from_name accepts, sorted."""

def rasterize(
    histories: ArrayLike,
    lanes: Optional[Sequence[ArrayLike]] = None,
    occupancy: Optional[ArrayLike] = None,
    map_origin: Optional[Sequence[float]] = None,
    map_resolution: Optional[float] = None,
    height: int = 660,
    width: int = 60,
    resolution: float = 0.1524,
    neighbors: Neighbors = None,
    headings: Optional[ArrayLike] = None,
    heading_up: bool = False,
    lane_width: float = 1.0,
) -> npt.NDArray[np.uint8]:
    """[N, 3, height, width] agent-centred context crops drawn as the reference pipeline does:
    R = neighbours' histories, G = own history, B = lanes or the occupancy image.

    At most 2**24 pixels per crop and 2**31 bytes in all; NaN and inf are refused."""

def replay(
    path: Union[str, PathLike[str]],
    out: Optional[Union[str, PathLike[str]]] = None,
    models: Union[None, "Model", str, PathLike[str], Mapping[str, Union["Model", str, PathLike[str]]]] = None,
    threads: Optional[int] = 1,
    every: int = 1,
    topic: Optional[str] = None,
    pad: bool = False,
    rollout: Rollout = "interactive",
    timeout: float = 1.0,
    frame_id: str = "map",
    hdr_samples: Optional[int] = None,
    metrics_json: Optional[Union[str, PathLike[str]]] = None,
    scene_memory: bool = True,
) -> Dict[str, Any]:
    """Replay an MCAP log as `mfp-cli replay` does; returns its `--metrics-json` document.
    `scene_memory=False` is `--no-scene-memory`."""

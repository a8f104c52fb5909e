"""The learned policies (paper Fig. 3) and their single-file checkpoints.

:class:`VisuomotorPolicy`: image (1, 64, 64) -> three strided conv layers -> flattened features,
concatenated with the reference window X_des_t (N+1, 8, world frame, absolute: the policy never
sees its position, so the window cannot be made relative to it) and o_other (5) -> fully
connected layers -> two heads: u (3) and an auxiliary state estimate (8) used only in the loss.

:class:`StatePolicy` (SA, the authors' earlier method): state estimate x (8) and the reference
window -> fully connected layers -> the same two heads.

Both normalise every input and output with statistics stored as buffers (see
:mod:`tubeaug.learning.normalization`). u is clipped to U only at inference (:meth:`forward`);
training uses the unclipped output (:meth:`forward_normalized`): a clamp has zero gradient outside
U and a tanh squashing cannot reach labels saturated at the bound, while the MSE on labels inside
U pulls the output into U anyway.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar

import torch
from torch import nn
from torch.nn import functional as F

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_path
from tubeaug.learning.normalization import Normalizer, NormStats
from tubeaug.learning.records import N_OTHER
from tubeaug.sim.outcome import InputConstraints

# The environment's default input set U (the pipeline sets the task's own on every policy).
_U_LOWER, _U_UPPER = (tuple(map(float, b)) for b in InputConstraints().as_box(VehicleParams()))

POLICY_FORMAT = "tubeaug.policy"
POLICY_SCHEMA_VERSION = 1
Batch = Mapping[str, torch.Tensor]


@dataclass(frozen=True)
class PolicyConfig:
    """Architecture hyperparameters (shared by both policies; the state policy has no convs).

    Attributes:
        image_size: side of the square grayscale image [px].
        conv_channels: output channels of each conv layer (the paper uses three layers).
        conv_kernels: square kernel size of each conv layer (padding keeps "same" centring).
        conv_strides: stride of each conv layer.
        hidden: widths of the fully connected layers after the concatenation.
        window: states per reference window, N + 1.
        u_lower: lower corner of U [rad, rad, m/s^2] (roll_cmd, pitch_cmd, thrust_cmd); default
            the environment's default U.
        u_upper: upper corner of U.
        min_std: floor of every normalisation std of physical quantities (SI units).
        image_min_std: floor of the image std [grey levels].
        input_blur_px: a fixed Gaussian low-pass of the image before everything else, sigma
            [px] (0: none). It removes the fine texture in which renders of a reconstructed
            mesh (a blend of views, blurrier) differ from the camera's own images, so that a
            policy trained on the former sees the same input from the latter.
    """

    image_size: int = 64
    conv_channels: tuple[int, ...] = (16, 32, 32)
    conv_kernels: tuple[int, ...] = (5, 3, 3)
    conv_strides: tuple[int, ...] = (2, 2, 2)
    hidden: tuple[int, ...] = (192, 128)
    window: int = 31
    u_lower: tuple[float, ...] = field(default_factory=lambda: _U_LOWER)
    u_upper: tuple[float, ...] = field(default_factory=lambda: _U_UPPER)
    min_std: float = 1e-2
    image_min_std: float = 1.0
    input_blur_px: float = 0.0

    def __post_init__(self) -> None:
        for name in ("conv_channels", "conv_kernels", "conv_strides", "hidden", "u_lower",
                     "u_upper"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        n = len(self.conv_channels)
        require(n >= 1, "policy.conv_channels", "needs at least one conv layer")
        require(len(self.conv_kernels) == n and len(self.conv_strides) == n, "policy.conv_kernels",
                f"conv_channels, conv_kernels and conv_strides must have equal lengths ({n})")
        require(all(int(c) >= 1 for c in self.conv_channels), "policy.conv_channels",
                "must be >= 1")
        require(all(int(k) >= 1 for k in self.conv_kernels), "policy.conv_kernels", "must be >= 1")
        require(all(int(s) >= 1 for s in self.conv_strides), "policy.conv_strides", "must be >= 1")
        require(len(self.hidden) >= 1 and all(int(h) >= 1 for h in self.hidden), "policy.hidden",
                f"needs at least one layer of positive width, got {self.hidden}")
        require(self.window >= 2, "policy.window", f"must be N + 1 >= 2, got {self.window}")
        require(self.image_size >= 1, "policy.image_size", f"must be >= 1, got {self.image_size}")
        require(len(self.u_lower) == NU and len(self.u_upper) == NU, "policy.u_lower",
                f"U needs {NU} lower and upper bounds")
        require(all(lo < hi for lo, hi in zip(self.u_lower, self.u_upper, strict=True)),
                "policy.u_upper", f"every upper bound must exceed its lower bound: "
                                  f"{self.u_lower} vs {self.u_upper}")
        require(self.min_std > 0, "policy.min_std", "must be positive")
        require(self.image_min_std > 0, "policy.image_min_std", "must be positive")
        require(0 <= self.input_blur_px <= 8, "policy.input_blur_px",
                f"must lie in [0, 8] px, got {self.input_blur_px}")

    def feature_side(self) -> int:
        """Side of the last conv layer's feature map [px]."""
        side = self.image_size
        for k, s in zip(self.conv_kernels, self.conv_strides, strict=True):
            side = (side + 2 * (k // 2) - k) // s + 1
        return side


class PolicyNet(nn.Module, ABC):
    """Common part of the policies: normalisation, heads, clipping, loss and checkpoint identity.

    Subclasses set ``architecture`` (the name stored in checkpoints), ``input_keys`` (the order
    of :meth:`forward`'s positional inputs) and implement :meth:`trunk`.
    """

    architecture: ClassVar[str]
    input_keys: ClassVar[tuple[str, ...]]
    u_lower: torch.Tensor  # buffer: lower corner of U
    u_upper: torch.Tensor  # buffer: upper corner of U

    def __init__(self, config: PolicyConfig, trunk_width: int) -> None:
        super().__init__()
        require(isinstance(config, PolicyConfig), "policy.config", "expected a PolicyConfig")
        self.config = config
        self.normalizer = Normalizer()
        self.register_buffer("u_lower", torch.tensor(config.u_lower, dtype=torch.float32))
        self.register_buffer("u_upper", torch.tensor(config.u_upper, dtype=torch.float32))
        layers: list[nn.Module] = []
        width = trunk_width
        for h in config.hidden:
            layers += [nn.Linear(width, int(h)), nn.ReLU()]
            width = int(h)
        self.mlp = nn.Sequential(*layers)
        self.head_u = nn.Linear(width, NU)
        self.head_state = nn.Linear(width, NX)

    @abstractmethod
    def trunk(self, batch: Batch) -> torch.Tensor:
        """Features (B, trunk_width) of normalised inputs built from the raw ``batch``."""

    def forward_normalized(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor]:
        """Unclipped outputs in normalised units: u (B, 3) and state (B, 8)."""
        h = self.mlp(self.trunk(batch))
        return self.head_u(h), self.head_state(h)

    def forward(self, *inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Inference: u (B, 3) clipped to U [rad, rad, m/s^2] and the state estimate (B, 8)."""
        batch = dict(zip(self.input_keys, inputs, strict=True))
        u_n, x_n = self.forward_normalized(batch)
        u = self.normalizer.u.denormalize(u_n)
        u = torch.minimum(torch.maximum(u, self.u_lower), self.u_upper)
        return u, self.normalizer.state.denormalize(x_n)

    def loss(self, batch: Batch, aux_weight: float
             ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(total, u MSE, state MSE), both MSEs in normalised units, total = u + w * state."""
        u_n, x_n = self.forward_normalized(batch)
        lu = torch.mean((u_n - self.normalizer.u.normalize(batch["u"])) ** 2)
        lx = torch.mean((x_n - self.normalizer.state.normalize(batch["state"])) ** 2)
        return lu + aux_weight * lx, lu, lx

    def fit_normalization(self, stats: NormStats) -> None:
        """Set the normalisation buffers from training-data statistics."""
        self.normalizer.fit(stats, self.config.min_std, self.config.image_min_std)

    def num_parameters(self) -> int:
        """Number of trainable parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    def example_inputs(self, batch: int = 1) -> tuple[torch.Tensor, ...]:
        """Zero inputs of the right shapes and dtypes, in ``input_keys`` order."""
        c = self.config
        shapes = {"image": (batch, 1, c.image_size, c.image_size), "other": (batch, N_OTHER),
                  "reference": (batch, c.window, NX), "state": (batch, NX)}
        return tuple(torch.zeros(shapes[k], dtype=torch.uint8 if k == "image" else torch.float32)
                     for k in self.input_keys)


class GaussianBlur(nn.Module):
    """A fixed (not trained) Gaussian low-pass of single-channel images (B, 1, H, W), edges
    replicated; the identity for sigma 0. Its kernel is rebuilt from the config (a buffer that
    is not saved) and is part of the exported ONNX graph."""

    kernel: torch.Tensor

    def __init__(self, sigma_px: float) -> None:
        super().__init__()
        self.sigma_px = float(sigma_px)
        radius = int(math.ceil(3 * self.sigma_px)) if self.sigma_px > 0 else 0
        x = torch.arange(-radius, radius + 1, dtype=torch.float64)
        g = torch.exp(-0.5 * (x / max(self.sigma_px, 1e-12)) ** 2)
        g = (g / g.sum()).to(torch.float32)
        self.radius = radius
        self.register_buffer("kernel", (g[:, None] * g[None, :])[None, None].clone(),
                             persistent=False)  # derived from the config, not saved

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        if self.radius == 0:
            return image
        r = self.radius
        padded = F.pad(image, (r, r, r, r), mode="replicate")
        return F.conv2d(padded, self.kernel.to(padded.dtype))


class VisuomotorPolicy(PolicyNet):
    """pi(image, o_other, X_des) -> u, the paper's visuomotor policy (Fig. 3)."""

    architecture = "VisuomotorPolicy"
    input_keys = ("image", "other", "reference")

    def __init__(self, config: PolicyConfig | None = None) -> None:
        config = config or PolicyConfig()
        side = config.feature_side()
        width = int(config.conv_channels[-1]) * side * side + N_OTHER + config.window * NX
        super().__init__(config, width)
        convs: list[nn.Module] = []
        c_in = 1
        for c, k, s in zip(config.conv_channels, config.conv_kernels, config.conv_strides,
                           strict=True):
            convs += [nn.Conv2d(c_in, int(c), int(k), int(s), int(k) // 2), nn.ReLU()]
            c_in = int(c)
        self.conv = nn.Sequential(*convs, nn.Flatten())
        self.blur = GaussianBlur(config.input_blur_px)

    def trunk(self, batch: Batch) -> torch.Tensor:
        n = self.normalizer
        img = n.image.normalize(self.blur(batch["image"].to(torch.float32)))
        ref = n.reference.normalize(batch["reference"]).flatten(1)
        return torch.cat([self.conv(img), n.other.normalize(batch["other"]), ref], dim=1)


class StatePolicy(PolicyNet):
    """pi(x, X_des) -> u, the state-input policy of SA (input: a state estimate x (8))."""

    architecture = "StatePolicy"
    input_keys = ("state", "reference")

    def __init__(self, config: PolicyConfig | None = None) -> None:
        config = config or PolicyConfig()
        super().__init__(config, NX + config.window * NX)

    def trunk(self, batch: Batch) -> torch.Tensor:
        n = self.normalizer
        ref = n.reference.normalize(batch["reference"]).flatten(1)
        return torch.cat([n.state.normalize(batch["state"]), ref], dim=1)


ARCHITECTURES: dict[str, Callable[[PolicyConfig], PolicyNet]] = {
    VisuomotorPolicy.architecture: VisuomotorPolicy,
    StatePolicy.architecture: StatePolicy,
}


def policy_payload(policy: PolicyNet) -> dict[str, Any]:
    """Everything needed to rebuild ``policy``: architecture, config and state dict (on CPU)."""
    return {
        "format": POLICY_FORMAT, "schema_version": POLICY_SCHEMA_VERSION,
        "architecture": policy.architecture, "config": dataclasses.asdict(policy.config),
        "state_dict": {k: v.detach().to("cpu").clone() for k, v in policy.state_dict().items()},
        "tubeaug_version": metadata.version("tubeaug"),
    }


def atomic_torch_save(obj: Any, path: Path) -> None:
    """torch.save ``obj`` to ``path`` atomically (:func:`tubeaug.io.atomic_path`)."""
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def save_policy(policy: PolicyNet, path: str | Path) -> Path:
    """Write ``policy`` (weights, normalisation, config, architecture) to one file atomically."""
    path = Path(path)
    require(path.parent.is_dir(), str(path), "parent folder does not exist")
    atomic_torch_save(policy_payload(policy), path)
    return path


def policy_from_payload(blob: Any, source: str,
                        architecture: str | type[PolicyNet] | None = None) -> PolicyNet:
    """Rebuild a policy from :func:`policy_payload`'s dict; ``source`` names it in errors."""
    require(isinstance(blob, dict) and blob.get("format") == POLICY_FORMAT, source,
            "not a tubeaug policy checkpoint")
    version = blob.get("schema_version")
    require(version == POLICY_SCHEMA_VERSION, source,
            f"policy schema version {version}, this tubeaug reads {POLICY_SCHEMA_VERSION}")
    name = blob.get("architecture")
    if architecture is not None:
        want = architecture if isinstance(architecture, str) else architecture.architecture
        require(name == want, source, f"checkpoint holds a {name}, expected a {want}")
    require(name in ARCHITECTURES, source,
            f"unknown architecture {name!r}; known: {sorted(ARCHITECTURES)}")
    config = PolicyConfig(**blob["config"])
    policy = ARCHITECTURES[name](config)
    try:
        policy.load_state_dict(blob["state_dict"], strict=True)
    except RuntimeError as exc:
        raise ConfigError(source, f"weights do not fit a {name} with its stored config: "
                                  f"{exc}") from exc
    return policy.eval()


def load_policy(path: str | Path, architecture: str | type[PolicyNet] | None = None) -> PolicyNet:
    """Load a policy file (or a trainer checkpoint, taking its policy) onto the CPU, in eval mode.

    Raises:
        ConfigError: missing or corrupt file, another schema version, or (if ``architecture`` is
            given) a checkpoint of another architecture.
    """
    path = Path(path)
    require(path.is_file(), str(path), "policy file does not exist")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt files
        raise ConfigError(str(path), f"cannot read the policy file ({exc})") from exc
    if isinstance(blob, dict) and "policy" in blob and "optimizer" in blob:
        blob = blob["policy"]
    return policy_from_payload(blob, str(path), architecture)


def _same_tensors(a: Mapping[str, torch.Tensor], b: Mapping[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def policies_equal(a: PolicyNet, b: PolicyNet) -> bool:
    """Same architecture, config and bit-identical parameters and buffers."""
    return (a.architecture == b.architecture and a.config == b.config
            and _same_tensors(a.state_dict(), b.state_dict()))


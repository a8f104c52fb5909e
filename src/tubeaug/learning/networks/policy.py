"""The learned policies (paper Fig. 3) and their single-file checkpoints.

:class:`VisuomotorPolicy`: image (1, 64, 64) -> each image standardised by its own mean and
std (invariant to the camera's gain and offset; schema-1 files hold the dataset normalisation)
-> strided conv layers (8 channels 5 x 5 stride 4, then 16 stride 2, 16 stride 1) and a 1 x 1
conv layer down to 8 channels (a bottleneck: the first dense layer's weights halve, every cell
of the map kept) -> the last 8 x 8 map flattened (or average-pooled to a coarser grid,
``encoder="pooled"``, or spatial-softmax keypoints),
concatenated with the reference window X_des_t (N+1, 8, world frame, absolute: the policy never
sees its position, so the window cannot be made relative to it) and o_other (5) -> fully
connected layers -> two heads: u (3) and an auxiliary state estimate (8) used only in the loss.
Why this design: ``docs/learning.md`` (the candidates, measured side by side).

:class:`StatePolicy` (SA, the authors' earlier method): state estimate x (8) and the reference
window -> fully connected layers -> the same two heads.

Both normalise every input and output with statistics stored as buffers (see
:mod:`tubeaug.learning.data.normalization`). u is clipped to U only at inference (:meth:`forward`);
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

from tubeaug.dynamics.params import VehicleParams
from tubeaug.dynamics.state import NU, NX
from tubeaug.errors import ConfigError, one_line, require
from tubeaug.io import atomic_path
from tubeaug.learning.data.normalization import Normalizer, NormStats
from tubeaug.learning.data.records import N_OTHER
from tubeaug.learning.networks.image_layers import GaussianBlur, ImageStandardize, SpatialSoftmax
from tubeaug.sim.outcome import InputConstraints

# The environment's default input set U (the pipeline sets the task's own on every policy).
_U_LOWER, _U_UPPER = (tuple(map(float, b)) for b in InputConstraints().as_box(VehicleParams()))

POLICY_FORMAT = "tubeaug.policy"
# 2: PolicyConfig gained image_norm, local_norm_px, encoder and pool_side. A version-1 file is
# read as what it was: dataset image normalisation and the dense encoder.
POLICY_SCHEMA_VERSION = 2
_LEGACY_CONFIG = {1: {"image_norm": "dataset", "encoder": "dense"}}
IMAGE_NORMS = ("dataset", "per_image", "local", "log_local")
ENCODERS = ("dense", "pooled", "keypoints")
Batch = Mapping[str, torch.Tensor]
#: the key of a batch's images through the visuomotor policy's fixed input layers (low-pass
#: and normalisation, :meth:`VisuomotorPolicy.fixed_inputs`), computed ahead of its step
PREPARED_IMAGE = "image_prepared"


@dataclass(frozen=True)
class PolicyConfig:
    """Architecture hyperparameters (shared by both policies; the state policy has no convs).

    Attributes:
        image_size: side of the square grayscale image [px].
        conv_channels: output channels of each conv layer (the paper's three, then a 1 x 1
            bottleneck; the default 8-16-16-8 with a stride-4 first layer does a fifth of the
            multiply-adds of the 16-32-32 network with a 1 x 1 bottleneck to 16: faster than
            the expert at batch 1 and, with the tube samples' unseen pixels filled, as robust,
            ``docs/learning.md``, "Speed").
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
        deploy_blur_px: an extra low-pass of the *deployed* policy, sigma [px] (0: none): in
            eval mode (closed-loop flights, the exported graph, every runner) the image is
            low-passed at :meth:`deployed_blur_px` = sqrt(input_blur_px^2 + deploy_blur_px^2),
            in training at ``input_blur_px``. When the training world's texture is blurrier
            than the room's (a reconstruction, a blend of views), the room's frames then reach
            the network blurrier than its training images rather than sharper, which no
            training camera shows (``docs/results/camera/README.md``, "The blurred texture").
            Validation losses are computed in eval mode, so they are the deployed policy's.
        image_norm: how the image is normalised before the first conv layer:
            ``"dataset"`` (one mean/std of the training images, the paper's), ``"per_image"``
            (each image by its own mean and std: exactly invariant to a camera's gain and
            offset) or ``"local"`` (local contrast normalisation: each pixel by the mean and
            std of a Gaussian window of sigma ``local_norm_px``, invariant to gain and offset
            that vary smoothly across the image, e.g. vignetting or uneven light) or
            ``"log_local"`` (the log image less its local mean, sigma ``local_norm_px``, then by
            its own mean and std: invariant to a gain field that varies smoothly across the
            image, i.e. to light that changes across the room; a single-scale retinex).
        local_norm_px: sigma of the local window of ``image_norm="local"`` and
            ``"log_local"`` [px].
        encoder: how the conv features reach the fully connected layers: ``"dense"`` (the
            whole last feature map flattened, the paper's), ``"pooled"`` (average-pooled to
            ``pool_side`` x ``pool_side`` cells, then flattened: the position information of a
            coarse grid at a fraction of the first layer's weights) or ``"keypoints"`` (a
            spatial softmax per channel, its expected image coordinates: 2 features a channel,
            as in end-to-end visuomotor learning).
        pool_side: side of the pooled grid of ``encoder="pooled"`` [cells] (at most the last
            feature map's side: a smaller image is not pooled).
    """

    image_size: int = 64
    conv_channels: tuple[int, ...] = (8, 16, 16, 8)
    conv_kernels: tuple[int, ...] = (5, 3, 3, 1)
    conv_strides: tuple[int, ...] = (4, 2, 1, 1)
    hidden: tuple[int, ...] = (192, 128)
    window: int = 31
    u_lower: tuple[float, ...] = field(default_factory=lambda: _U_LOWER)
    u_upper: tuple[float, ...] = field(default_factory=lambda: _U_UPPER)
    min_std: float = 1e-2
    image_min_std: float = 1.0
    input_blur_px: float = 0.0
    deploy_blur_px: float = 0.0
    image_norm: str = "per_image"
    local_norm_px: float = 8.0
    encoder: str = "dense"
    pool_side: int = 4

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
        require(0 <= self.deploy_blur_px <= 8, "policy.deploy_blur_px",
                f"must lie in [0, 8] px, got {self.deploy_blur_px}")
        require(self.image_norm in IMAGE_NORMS, "policy.image_norm",
                f"must be one of {IMAGE_NORMS}, got {self.image_norm!r}")
        require(0 < self.local_norm_px <= self.image_size, "policy.local_norm_px",
                f"must lie in (0, image_size] px, got {self.local_norm_px}")
        require(self.encoder in ENCODERS, "policy.encoder",
                f"must be one of {ENCODERS}, got {self.encoder!r}")
        side = self.feature_side()
        require(side >= 1, "policy.conv_strides",
                f"the conv layers leave no pixel of a {self.image_size} px image")
        require(self.pool_side >= 1 and side % self.pooled_side() == 0, "policy.pool_side",
                f"must divide the last feature map's side {side}, got {self.pool_side}")

    def deployed_blur_px(self) -> float:
        """Sigma of the deployed policy's input low-pass [px]: the training low-pass and the
        extra one of deployment, sqrt(input_blur_px^2 + deploy_blur_px^2)."""
        return math.hypot(self.input_blur_px, self.deploy_blur_px)

    def encoder_width(self) -> int:
        """Number of image features the encoder hands to the fully connected layers."""
        c = int(self.conv_channels[-1])
        if self.encoder == "keypoints":
            return 2 * c
        side = self.pooled_side() if self.encoder == "pooled" else self.feature_side()
        return c * side * side

    def pooled_side(self) -> int:
        """Side of the pooled grid: ``pool_side``, or the feature map's side if smaller."""
        return min(self.pool_side, self.feature_side())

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
        #: the camera its images come from (:func:`camera_text`): a camera file's mapping and
        #: the policy's view of its frames; None: the ideal pinhole of the image itself
        self.camera: dict[str, Any] | None = None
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

    def fixed_inputs(self, batch: Batch) -> dict[str, torch.Tensor]:
        """``batch`` with what its inputs give before the first trained layer computed ahead
        (a training step's preparation, :meth:`StepEngine.prepare
        <tubeaug.learning.training.step.StepEngine.prepare>`); :meth:`trunk` takes it from
        the batch instead of computing it. Here nothing: a copy of the batch."""
        return dict(batch)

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
        return self.bc_loss(u_n, x_n, batch, aux_weight)

    def bc_loss(self, u_n: torch.Tensor, x_n: torch.Tensor, batch: Batch, aux_weight: float
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`loss` of the outputs ``u_n``, ``x_n`` (normalised) for ``batch``'s labels."""
        lu = torch.mean((u_n - self.normalizer.u.normalize(batch["u"])) ** 2)
        lx = torch.mean((x_n - self.normalizer.state.normalize(batch["state"])) ** 2)
        return lu + aux_weight * lx, lu, lx

    def fit_normalization(self, stats: NormStats) -> None:
        """Set the normalisation buffers from training-data statistics.

        Raises:
            ConfigError: the training images of a visuomotor policy are all one grey level
                (image std 0): there is nothing to normalise or to learn from.
        """
        require(not self.uses_images or stats.image_std > 0, "stats.image_std",
                f"the {stats.count} training images are all of grey level "
                f"{stats.image_mean:.1f}: a blank camera or a world the views never see")
        self.normalizer.fit(stats, self.config.min_std, self.config.image_min_std)

    @property
    def uses_images(self) -> bool:
        """Whether the policy reads the camera image."""
        return "image" in self.input_keys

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


class VisuomotorPolicy(PolicyNet):
    """pi(image, o_other, X_des) -> u, the paper's visuomotor policy (Fig. 3).

    Image path: uint8 -> float -> fixed low-pass (``input_blur_px``) -> normalisation
    (``image_norm``) -> conv layers -> encoder (``encoder``: flattened, pooled or keypoints).
    """

    architecture = "VisuomotorPolicy"
    input_keys = ("image", "other", "reference")

    def __init__(self, config: PolicyConfig | None = None) -> None:
        config = config or PolicyConfig()
        width = config.encoder_width() + N_OTHER + config.window * NX
        super().__init__(config, width)
        convs: list[nn.Module] = []
        c_in = 1
        for c, k, s in zip(config.conv_channels, config.conv_kernels, config.conv_strides,
                           strict=True):
            convs += [nn.Conv2d(c_in, int(c), int(k), int(s), int(k) // 2), nn.ReLU()]
            c_in = int(c)
        side = config.feature_side()
        tail: list[nn.Module]
        if config.encoder == "keypoints":
            tail = [SpatialSoftmax(side, side)]
        elif config.encoder == "pooled":
            tail = [nn.AvgPool2d(side // config.pooled_side()), nn.Flatten()]
        else:
            tail = [nn.Flatten()]
        self.conv = nn.Sequential(*convs, *tail)
        self.blur = GaussianBlur(config.input_blur_px)
        # the deployed policy's low-pass (eval mode): the same module without an extra one
        self.deploy_blur = (GaussianBlur(config.deployed_blur_px()) if config.deploy_blur_px > 0
                            else self.blur)
        self.standardize = (ImageStandardize(config.image_norm, config.local_norm_px,
                                             config.image_min_std)
                            if config.image_norm != "dataset" else None)

    def normalized_image(self, image: torch.Tensor, deployed: bool | None = None
                         ) -> torch.Tensor:
        """The conv layers' input (B, 1, H, W) float from the raw uint8 image (low-passed as
        in training, or as deployed: ``PolicyConfig.deploy_blur_px``; ``deployed`` None: as
        the module's mode says, eval mode deployed)."""
        deployed = not self.training if deployed is None else deployed
        blur = self.deploy_blur if deployed else self.blur
        x = blur(image.to(torch.float32))
        if self.standardize is not None:
            return self.standardize(x)
        return self.normalizer.image.normalize(x)

    def fixed_inputs(self, batch: Batch) -> dict[str, torch.Tensor]:
        """``batch`` with :data:`PREPARED_IMAGE`: its images through the fixed (untrained)
        layers before the convolutions, as training computes them (:meth:`normalized_image`
        with the training low-pass, no gradient: nothing in them is trained)."""
        with torch.no_grad():
            return {**batch, PREPARED_IMAGE: self.normalized_image(batch["image"],
                                                                   deployed=False)}

    def trunk(self, batch: Batch) -> torch.Tensor:
        n = self.normalizer
        ref = n.reference.normalize(batch["reference"]).flatten(1)
        x = batch.get(PREPARED_IMAGE)
        if x is None:
            x = self.normalized_image(batch["image"])
        return torch.cat([self.conv(x), n.other.normalize(batch["other"]), ref], dim=1)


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
        **({} if policy.camera is None else {"camera": policy.camera}),
    }


def camera_text(camera: Mapping[str, Any] | None, image_size: int) -> str:
    """Which camera a policy expects, in one sentence (``camera``: :attr:`PolicyNet.camera`)."""
    if camera is None:
        return (f"the ideal pinhole camera: {image_size} x {image_size} images that already are "
                "its view (no camera file; a policy file from before real cameras)")
    model, view = camera["model"], camera["policy_view"]
    return (f"raw {model['image_width']} x {model['image_height']} frames of the camera "
            f"{model.get('camera_name', '?')!r} ({model.get('distortion_model', 'plumb_bob')} "
            f"lens), undistorted to a {view['width']} x {view['height']} pinhole of "
            f"{view['fov_deg']:g} deg")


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


def stored_config(config: Mapping[str, Any], schema_version: int) -> dict[str, Any]:
    """A policy config as stored by ``schema_version``, completed to this version's fields:
    the fields a file of that version lacks take the values it was built with (version 1:
    dataset image normalisation, the dense encoder), then the defaults."""
    out = dict(config)
    for key, value in _LEGACY_CONFIG.get(schema_version, {}).items():
        out.setdefault(key, value)
    for f in dataclasses.fields(PolicyConfig):
        if f.name not in out and f.default is not dataclasses.MISSING:
            out[f.name] = f.default
    return out


def policy_from_payload(blob: Any, source: str,
                        architecture: str | type[PolicyNet] | None = None) -> PolicyNet:
    """Rebuild a policy from :func:`policy_payload`'s dict; ``source`` names it in errors."""
    require(isinstance(blob, dict) and blob.get("format") == POLICY_FORMAT, source,
            "not a tubeaug policy checkpoint")
    version = blob.get("schema_version")
    require(version == POLICY_SCHEMA_VERSION or version in _LEGACY_CONFIG, source,
            f"policy schema version {version}; this tubeaug reads versions "
            f"{sorted([*_LEGACY_CONFIG, POLICY_SCHEMA_VERSION])}")
    name = blob.get("architecture")
    if architecture is not None:
        want = architecture if isinstance(architecture, str) else architecture.architecture
        require(name == want, source, f"checkpoint holds a {name}, expected a {want}")
    require(name in ARCHITECTURES, source,
            f"unknown architecture {name!r}; known: {sorted(ARCHITECTURES)}")
    stored = stored_config(blob["config"], int(version))
    try:
        config = PolicyConfig(**stored)
    except TypeError as exc:
        raise ConfigError(source, f"policy schema version {version} with an unknown config "
                                  f"field ({exc})") from exc
    policy = ARCHITECTURES[name](config)
    weights = blob.get("state_dict")
    require(isinstance(weights, Mapping), source, "not a tubeaug policy checkpoint (no weights)")
    try:
        policy.load_state_dict(weights, strict=True)
    except RuntimeError as exc:  # PyTorch lists every mismatch over many lines
        why = state_dict_mismatch(policy.state_dict(), weights) or one_line(exc)
        raise ConfigError(source, f"weights do not fit a {name} with its stored config: "
                                  f"{why}") from exc
    camera = blob.get("camera")
    require(camera is None
            or (isinstance(camera, dict) and {"model", "policy_view"} <= set(camera)),
            source, "its camera entry is not a camera file's mapping and a policy view")
    policy.camera = camera
    return policy.eval()


def _shape(value: Any) -> str:
    shape = getattr(value, "shape", None)
    return str(tuple(shape)) if shape is not None else type(value).__name__


def _first(items: list[str], shown: int, sep: str = ", ") -> str:
    more = f"{sep}and {len(items) - shown} more" if len(items) > shown else ""
    return sep.join(items[:shown]) + more


def state_dict_mismatch(expected: Mapping[str, Any], stored: Mapping[str, Any],
                        shown: int = 3) -> str:
    """How the weights ``stored`` (read from a file) differ from those a network ``expected``,
    on one line: the tensors of other shapes (``conv.0.weight: (8, 1, 5, 5) in the file,
    (16, 1, 5, 5) expected``), then the missing and the unexpected names, the first ``shown``
    of each kind; empty when every name and shape agrees."""
    shapes = [f"{k}: {_shape(stored[k])} in the file, {_shape(v)} expected"
              for k, v in expected.items() if k in stored and _shape(stored[k]) != _shape(v)]
    missing = [str(k) for k in expected if k not in stored]
    unexpected = [str(k) for k in stored if k not in expected]
    parts = [_first(shapes, shown, "; ")] if shapes else []
    if missing:
        parts.append(f"missing {_first(missing, shown)}")
    if unexpected:
        parts.append(f"unexpected {_first(unexpected, shown)}")
    return "; ".join(parts)


def torch_load(path: Path, what: str) -> Any:
    """``torch.load`` of the file ``path`` (a ``what``: "policy file", "checkpoint") onto the
    CPU, tensors and plain containers only.

    Raises:
        ConfigError: naming the file, with one line saying why it cannot be read (PyTorch's
            own text spans several lines and explains its defaults).
    """
    require(path.stat().st_size > 0, str(path), f"the {what} is empty")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt files
        raise ConfigError(str(path), f"cannot read the {what}: {_torch_reason(exc)}") from exc


def _torch_reason(exc: BaseException) -> str:
    """PyTorch's load error in one sentence: the unpickler's own complaint without the advice
    around it, else the message's first sentence."""
    text = " ".join(str(exc).split())
    if "WeightsUnpickler error:" in text:
        text = text.split("WeightsUnpickler error:", 1)[1].split("Check the documentation")[0]
        return f"not PyTorch weights ({text.strip().split('. ')[0].rstrip('.')})"
    first = text.split(". ")[0].rstrip(".")
    return one_line(exc) if not first else f"{type(exc).__name__}: {first[:200]}"


def load_policy(path: str | Path, architecture: str | type[PolicyNet] | None = None) -> PolicyNet:
    """Load a policy file (or a trainer checkpoint, taking its policy) onto the CPU, in eval mode.

    Raises:
        ConfigError: missing or corrupt file, another schema version, or (if ``architecture`` is
            given) a checkpoint of another architecture.
    """
    path = Path(path)
    require(path.is_file(), str(path), "policy file does not exist")
    blob = torch_load(path, "policy file")
    if isinstance(blob, dict) and "policy" in blob and "optimizer" in blob:
        blob = blob["policy"]
    return policy_from_payload(blob, str(path), architecture)


def _same_tensors(a: Mapping[str, torch.Tensor], b: Mapping[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def policies_equal(a: PolicyNet, b: PolicyNet) -> bool:
    """Same architecture, config and bit-identical parameters and buffers."""
    return (a.architecture == b.architecture and a.config == b.config
            and _same_tensors(a.state_dict(), b.state_dict()))


"""Which camera the vehicle carries (``camera_model:`` of a job's configuration).

``file: null`` keeps the ideal pinhole of the policy (the images of the project's earlier
results, bit for bit, and no OpenCV); ``file: downward_wide`` names a camera file shipped in
``tubeaug/configs/cameras/``; any other value is the path of a camera file in the ROS
``camera_info`` layout with a ``sensor:`` block (:mod:`tubeaug.vision.camera.model`).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from tubeaug.errors import ConfigError, require
from tubeaug.vision.camera.model import CameraModel, load_camera
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.rectify import PolicyView


def shipped_cameras() -> dict[str, Path]:
    """The camera files shipped with tubeaug, by name."""
    folder = Path(str(resources.files("tubeaug"))) / "configs" / "cameras"
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))}


@dataclass(frozen=True)
class CameraModelConfig:
    """The vehicle's camera.

    Attributes:
        file: None (the ideal pinhole of the policy), a shipped camera's name
            (:func:`shipped_cameras`) or a camera file's path.
        subframes: renders per frame spread over the exposure (motion blur; 1: none).
    """

    file: str | None = None
    subframes: int = 2

    def __post_init__(self) -> None:
        require(isinstance(self.subframes, int) and not isinstance(self.subframes, bool)
                and 1 <= self.subframes <= 16, "camera_model.subframes",
                f"must be a whole number in [1, 16], got {self.subframes!r}")
        if self.file is not None:
            require(isinstance(self.file, str) and self.file != "", "camera_model.file",
                    "must be a shipped camera's name or a camera file's path")
            require(self.file in shipped_cameras() or Path(self.file).is_file(),
                    "camera_model.file", f"no camera file {self.file!r} (shipped: "
                    f"{', '.join(shipped_cameras())})")

    @property
    def ideal(self) -> bool:
        """Whether the vehicle carries the policy's ideal pinhole."""
        return self.file is None

    def check(self, policy: CameraConfig) -> None:
        """Refuse, before any work, a camera file that is bad or whose frames cannot give the
        policy's view (a sensor smaller than the policy's input, a view that leaves the frame):
        one ConfigError naming the field."""
        if not self.ideal:
            model = self.load()
            try:
                PolicyView(model.lens, policy)
            except ConfigError as err:
                raise ConfigError(f"camera_model.file {self.file}: {err.field}",
                                  err.reason) from err

    def load(self) -> CameraModel:
        """The camera model of the file (ConfigError naming the field if it is bad)."""
        require(self.file is not None, "camera_model.file", "the ideal camera has no file")
        assert self.file is not None
        try:
            return load_camera(shipped_cameras().get(self.file, Path(self.file)))
        except ConfigError as err:  # the file and its field
            raise ConfigError(f"camera_model.file {self.file}: {err.field}", err.reason) from err

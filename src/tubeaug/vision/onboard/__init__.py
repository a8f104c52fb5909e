"""The vehicle's one camera in flight: a world's renders seen through a real camera model
(:mod:`tubeaug.vision.camera`), with per-episode state, and the policy's view of its frames."""

"""Episode videos: what is written decodes to the frames drawn, camera panel and top view."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import av
import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.eval.video import (
    EpisodeFrames,
    VideoOptions,
    compose_frames,
    episode_frames,
    frame_steps,
    write_episode_video,
)
from tubeaug.eval.video_draw import VEHICLE, swept_boxes, video_layout
from tubeaug.media import VideoFormat, write_video
from tubeaug.sim.outcome import Outcome

T = 30
DT = 0.1
FPS = 10
HOLD_S = 0.5  # -> 5 held frames at 10 fps
N_PLAN = 10
TUBE_Z = np.array([0.3, 0.25, 0.1, 0.3, 0.3, 0.2, 0.05, 0.05])
OPTIONS = VideoOptions(hold_s=HOLD_S, threads=1)


def _images(n: int) -> np.ndarray:
    """8-px checkerboard (grey levels 40 and 200) with a white 16-px square moving right."""
    i, j = np.mgrid[0:64, 0:64]
    board = np.where((i // 8 + j // 8) % 2 == 0, 40, 200).astype(np.uint8)
    out = np.repeat(board[None], n, axis=0)
    for k in range(n):
        c = (2 * k) % 48
        out[k, 24:40, c:c + 16] = 255
    return out


def _episode(outcome: str = "WALL", **kw: object) -> EpisodeFrames:
    """A straight flight from (-3, -1) to (3, 1.5) at 1.5 m altitude; reference 0.5 m above."""
    s = np.linspace(0.0, 1.0, T + 1)
    x = np.zeros((T + 1, 8))
    x[:, 0], x[:, 1], x[:, 2] = -3 + 6 * s, -1 + 2.5 * s, 1.5
    x[:, 3], x[:, 4] = 6 / (T * DT), 2.5 / (T * DT)
    x_des = x.copy()
    x_des[:, 1] += 0.5
    idx = np.minimum(np.arange(T)[:, None] + np.arange(N_PLAN + 1)[None], T)
    args: dict[str, object] = dict(
        x=x, x_des=x_des, images=_images(T + 1), dt=DT, lower=np.array([-5.25, -3.25, 0.5]),
        upper=np.array([5.25, 3.25, 3.0]), wind=np.tile([2.0, 0.0, 0.0], (T, 1)),
        x_bar_plan=x[idx], tube_z=TUBE_Z, outcome=outcome, end_step=T,
        title="expert, noise+wind, seed 0")
    args.update(kw)
    return EpisodeFrames(**args)  # type: ignore[arg-type]


def _decode(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert stream.codec_context.pix_fmt == "yuv420p"
        return [f.to_ndarray(format="rgb24") for f in container.decode(stream)]


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[EpisodeFrames, Path, list]:
    frames = _episode()
    path = write_episode_video(frames, tmp_path_factory.mktemp("video") / "ep.mp4", fps=FPS,
                               options=OPTIONS)
    return frames, path, _decode(path)


def test_container_frame_count_and_size(written: tuple) -> None:
    frames, path, decoded = written
    assert path.suffix == ".mp4" and path.stat().st_size > 0
    n_hold = int(round(HOLD_S * FPS))
    assert len(decoded) == T + 1 + n_hold == len(frame_steps(frames, FPS, OPTIONS))
    lay = video_layout(frames, OPTIONS)
    assert lay.width % 2 == 0 and lay.height % 2 == 0
    assert all(f.shape == (lay.height, lay.width, 3) for f in decoded)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.average_rate == FPS
        assert container.metadata.get("title") == frames.title


def test_no_temporary_file_is_left_and_a_file_is_replaced(tmp_path: Path) -> None:
    frames = _episode(x=np.zeros((3, 8)), x_des=np.zeros((3, 8)), images=_images(3),
                      wind=None, x_bar_plan=None, tube_z=None, end_step=None)
    target = tmp_path / "sub" / "short.mp4"
    write_episode_video(frames, target, options=VideoOptions(hold_s=0.0, threads=1))
    first = target.stat().st_size
    write_episode_video(frames, target, options=VideoOptions(hold_s=2.0, threads=1))
    assert sorted(p.name for p in target.parent.iterdir()) == ["short.mp4"]
    assert len(_decode(target)) == 3 + 20 and target.stat().st_size != first


def test_camera_panel_matches_the_upscaled_image(written: tuple) -> None:
    frames, _, decoded = written
    lay = video_layout(frames, OPTIONS)
    left, top, right, bottom = lay.camera_box
    s = OPTIONS.camera_scale
    assert (right - left, bottom - top) == (64 * s, 64 * s)
    for k in (0, 7, 15, T):
        expected = np.kron(frames.images[k].astype(float), np.ones((s, s)))
        got = decoded[k][top:bottom, left:right].astype(float).mean(axis=2)
        assert np.abs(got - expected).mean() < 2.0, k
    # the moving square is where it was drawn: columns 2k..2k+16 of image k are white
    k = 10
    got = decoded[k][top:bottom, left:right].mean(axis=2)
    assert got[28 * s:36 * s, (2 * k + 2) * s:(2 * k + 14) * s].mean() > 245


def test_decoded_frames_match_the_drawn_frames(written: tuple) -> None:
    frames, _, decoded = written
    drawn = list(compose_frames(frames, FPS, OPTIONS))
    assert len(drawn) == len(decoded)
    for k in (0, 12, len(drawn) - 1):
        assert np.abs(drawn[k].astype(float) - decoded[k]).mean() < 2.5, k


def test_top_view_follows_the_vehicle(written: tuple) -> None:
    frames, _, decoded = written
    lay = video_layout(frames, OPTIONS)
    vl, vt, vr, vb = lay.top_view_box
    first, mid = decoded[0][vt:vb, vl:vr].astype(float), decoded[15][vt:vb, vl:vr].astype(float)
    assert np.abs(first - mid).mean() > 1.0  # the top view changes as the vehicle moves
    for k in (0, 15, 25):
        col, row = np.round(lay.to_pixels(frames.x[k, :2])).astype(int)
        here = decoded[k][row - 1:row + 2, col - 1:col + 2].reshape(-1, 3).mean(axis=0)
        assert np.abs(here - VEHICLE).max() < 40, (k, here)  # the vehicle is drawn at x[k]
        assert np.abs(decoded[0 if k else 25][row, col] - VEHICLE).max() > 60  # and not later


def test_plan_tube_and_held_outcome(written: tuple) -> None:
    frames, _, _ = written
    lay = video_layout(frames, OPTIONS)
    drawn = list(compose_frames(frames, FPS, OPTIONS))
    k, j = 10, 6
    inside = frames.x_bar_plan[k, j, :2] + np.array([0.0, 0.7 * TUBE_Z[1]])  # off the plan line
    col, row = np.round(lay.to_pixels(inside)).astype(int)
    r, g, b = drawn[k][row, col].astype(int)
    assert b > r + 30  # tinted by the tube
    no_tube = list(compose_frames(_episode(tube_z=None), FPS, OPTIONS))
    assert tuple(no_tube[k][row, col]) == (255, 255, 255)
    # the outcome is written on the last frame only, which is then held
    silent = list(compose_frames(_episode(outcome=""), FPS, OPTIONS))
    assert all(np.array_equal(a, b) for a, b in zip(drawn[:T], silent[:T], strict=True))
    assert not np.array_equal(drawn[T], silent[T])
    assert all(np.array_equal(drawn[T], f) for f in drawn[T:])


def test_stride_and_diverged_last_state(tmp_path: Path) -> None:
    frames = _episode(outcome="DIVERGED")
    x = frames.x.copy()
    x[-1] = np.nan
    diverged = _episode(x=x, outcome="DIVERGED")
    opts = VideoOptions(stride=4, hold_s=0.0, threads=1)
    steps = frame_steps(diverged, FPS, opts)
    assert steps == [*range(0, T + 1, 4), T]
    path = write_episode_video(diverged, tmp_path / "d.mp4", fps=5, options=opts)
    assert len(_decode(path)) == len(steps)


def test_builder_from_plain_arrays() -> None:
    ref = _episode()
    floats = ref.images[:, None].astype(float) / 255.0  # (T+1, 1, H, W) in [0, 1]
    wind_per_state = np.vstack([ref.wind, ref.wind[-1:]])
    built = episode_frames(ref.x, ref.x_des, DT, images=floats, wind=wind_per_state,
                           x_bar_plan=ref.x_bar_plan, tube_z=TUBE_Z, outcome=Outcome.WALL,
                           title=ref.title)
    assert np.array_equal(built.images, ref.images)
    assert built.wind.shape == (T, 3) and built.outcome == "WALL" and built.end_step == T
    assert np.array_equal(built.lower, [-5.25, -3.25, 0.5])  # the room by default
    state_box = episode_frames(ref.x, ref.x_des, DT, images=ref.images,
                               lower=-np.arange(1.0, 9.0), upper=np.arange(1.0, 9.0))
    assert np.array_equal(state_box.upper, [1.0, 2.0, 3.0])  # a state box's position part
    assert episode_frames(ref.x, ref.x_des, DT, images=ref.images, outcome=3).outcome == "FLOOR"

    class Box:  # e.g. the expert's Tube.z
        lower, upper = -TUBE_Z, TUBE_Z

    calls = []

    def render(states: np.ndarray) -> np.ndarray:
        calls.append(len(states))
        return np.full((len(states), 8, 8), 7, dtype=np.uint8)

    x = ref.x.copy()
    x[-1] = np.inf
    rendered = episode_frames(x, ref.x_des, DT, render=render, x_bar_plan=ref.x_bar_plan,
                              tube_z=Box())
    assert calls == [T] and rendered.image_size == (8, 8)
    assert (rendered.images[:-1] == 7).all() and (rendered.images[-1] == 255).all()
    assert np.array_equal(rendered.tube_z, TUBE_Z)


def test_swept_boxes_cover_the_box_moved_along_the_plan() -> None:
    from matplotlib.path import Path as MplPath

    pts = np.array([[0.0, 0.0], [10.0, 5.0], [4.0, 9.0]])
    polys = swept_boxes(pts, (2.0, 1.0))
    assert polys.shape == (2, 6, 2)
    probes = [(-2, -1), (12, 6), (8, 4), (5, 2.5), (2, 10), (6, 8), (7, 7)]
    covered = [any(MplPath(p).contains_point(q, radius=1e-6) or
                   MplPath(p).contains_point(q, radius=-1e-6) for p in polys) for q in probes]
    assert all(covered)
    assert not any(MplPath(p).contains_point((5.0, -1.5)) for p in polys)  # below the band


@pytest.mark.parametrize(("change", "field"), [
    (dict(x_des=np.zeros((T, 8))), "frames.x_des"),
    (dict(x=np.zeros((T + 1, 6))), "frames.x"),
    (dict(images=_images(T)), "frames.images"),
    (dict(images=_images(T + 1).astype(float)), "frames.images"),
    (dict(images=np.zeros((T + 1, 64)), ), "frames.images"),
    (dict(wind=np.zeros((T + 1, 3))), "frames.wind"),
    (dict(x_bar_plan=np.zeros((T - 1, 5, 8))), "frames.x_bar_plan"),
    (dict(x_bar_plan=None), "frames.tube_z"),
    (dict(tube_z=-TUBE_Z), "frames.tube_z"),
    (dict(end_step=T + 1), "frames.end_step"),
    (dict(upper=np.array([5.0, -4.0, 3.0])), "frames.upper"),
    (dict(lower=np.zeros(2)), "frames.lower"),
    (dict(dt=0.0), "frames.dt"),
    (dict(outcome=Outcome.WALL), "frames.outcome"),
])
def test_bad_episode_gives_one_config_error(change: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        _episode(**change)
    assert err.value.field == field


@pytest.mark.parametrize(("call", "field"), [
    (lambda f, d: write_episode_video(f, d / "v.gif"), "path"),
    (lambda f, d: write_episode_video(f, d / "v.mp4", fps=0), "fps"),
    (lambda f, d: write_episode_video(f.x, d / "v.mp4"), "frames"),
    (lambda f, d: VideoOptions(stride=0), "video.stride"),
    (lambda f, d: VideoOptions(preset="instant"), "video.preset"),
    (lambda f, d: episode_frames(f.x, f.x_des, DT), "images"),
    (lambda f, d: episode_frames(f.x, f.x_des, DT, images=f.images, outcome=99), "outcome"),
    (lambda f, d: episode_frames(f.x, f.x_des, DT, images=f.images * 2.0), "images"),
])
def test_bad_call_gives_one_config_error_and_writes_nothing(call: object, field: str,
                                                            tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        call(_episode(), tmp_path)  # type: ignore[operator]
    assert err.value.field == field
    assert list(tmp_path.iterdir()) == []


def test_the_one_encoder_writes_grey_frames_losslessly_and_atomically(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    grey = rng.integers(0, 256, (6, 16, 24), dtype=np.uint8)
    lossless = VideoFormat(fps=10, pix_fmt="yuvj444p", options={"qp": "0"})
    path = write_video(tmp_path / "g.mp4", grey, 24, 16, lossless)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.average_rate == 10 and stream.codec_context.pix_fmt == "yuvj444p"
        back = np.stack([f.to_ndarray(format="gray") for f in container.decode(stream)])
    assert np.array_equal(back, grey)
    # a frame of the wrong size fails with one error naming it, and leaves nothing behind
    frames = [np.zeros((16, 24, 3), np.uint8), np.zeros((8, 8, 3), np.uint8)]
    with pytest.raises(ConfigError) as err:
        write_video(tmp_path / "bad.mp4", frames, 24, 16, VideoFormat(fps=10))
    assert err.value.field == "video.frame"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.mp4"]
    with pytest.raises(ConfigError, match="video.pix_fmt"):
        VideoFormat(fps=10, pix_fmt="rgb24")


def test_install_hints_name_only_extras_that_exist() -> None:
    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    extras = set(project["optional-dependencies"])
    assert any(d.startswith("av") for d in project["dependencies"])  # PyAV: no extra needed
    named = {(p.name, extra) for p in (root / "src" / "tubeaug").rglob("*.py")
             for group in re.findall(r"tubeaug\[([a-z,]+)\]", p.read_text())
             for extra in group.split(",")}
    assert named, "the package names some extras in its install hints"
    assert {e for _, e in named} <= extras, sorted(n for n in named if n[1] not in extras)

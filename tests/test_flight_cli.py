"""`tubeaug flight export` -> `flight import` round-trips a simulated flight exactly; the
imported labels are the flown expert's; `flight replay` runs a policy on the log; policy.json
states the ONNX file's inputs and outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tubeaug.cli import main
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.eval.expert import fly_expert
from tubeaug.flight.bag import read_log, write_log
from tubeaug.flight.imported import read_imported
from tubeaug.flight.log import same_log
from tubeaug.io import read_json
from tubeaug.learning.deployment.card import PolicyCard, write_policy_card
from tubeaug.learning.deployment.inference import OnnxPolicy, export_onnx
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy

ROOT = Path(__file__).resolve().parents[1]
CAMERA = ROOT / "examples" / "flight" / "camera_distorted.yaml"
STEPS = 12


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("flight") / "sim"
    assert main(["flight", "export", str(path), "--steps", str(STEPS), "--camera", str(CAMERA),
                 "--encoding", "bgr8", "--world", "unlit"]) == 0
    return path


def test_export_then_import_round_trips_exactly(bag: Path, tmp_path: Path) -> None:
    log = read_log(bag)
    assert log.encoding == "bgr8" and log.plan is not None and log.wind is not None
    assert log.lens is not None and log.lens.camera_matrix[0][0] == 108.0
    assert len(log.odometry) == (STEPS - 1) * 10 + 1 and len(log.frames) == 34  # 100, 30 Hz
    write_log(log, tmp_path / "again", encoding="mono8")
    assert same_log(log, read_log(tmp_path / "again"))


def test_import_gives_the_flown_experts_labels(bag: Path, tmp_path: Path) -> None:
    assert main(["flight", "import", str(bag), "--out", str(tmp_path / "imp")]) == 0
    imp = read_imported(tmp_path / "imp")
    rec = fly_expert(build_task(TaskConfig()), "noise", [0])[0].record
    np.testing.assert_allclose(imp.demonstration.u, rec.u[:STEPS], atol=1e-9)
    np.testing.assert_allclose(imp.demonstration.x_bar, rec.x_bar0[:STEPS], atol=1e-9)
    assert imp.report.plan and imp.report.plan_max_abs_diff is not None
    assert imp.report.plan_max_abs_diff < 1e-9  # the logged plan is the replayed one
    assert imp.report.frame_offset_max_s <= 1 / 60 and imp.report.odometry_offset_max_s == 0


def _tiny_policy(tmp_path: Path) -> tuple[VisuomotorPolicy, Path]:
    task = build_task(TaskConfig())
    cfg = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(16, 16),
                       window=task.horizon + 1, u_lower=task.plant.input_lower,
                       u_upper=task.plant.input_upper)
    policy = VisuomotorPolicy(cfg)
    from tubeaug.vision.camera.model import load_camera

    policy.camera = {"model": load_camera(CAMERA).to_mapping(),
                     "policy_view": {"fov_deg": 100.0, "width": 16, "height": 16}}
    return policy, export_onnx(policy, tmp_path / "policy.onnx")


def test_policy_card_states_the_onnx_inputs_and_outputs(tmp_path: Path) -> None:
    policy, onnx = _tiny_policy(tmp_path)
    card = read_json(write_policy_card(policy, 0.1, tmp_path / "policy.json"), PolicyCard)
    session = OnnxPolicy(onnx).session
    assert [(i.name, i.shape) for i in card.inputs] == [
        (i.name, tuple(i.shape)) for i in session.get_inputs()]
    assert [o.name for o in card.outputs] == [o.name for o in session.get_outputs()]
    assert card.control_rate_hz == pytest.approx(10.0)
    assert card.command_upper == policy.config.u_upper and card.camera == policy.camera
    assert json.loads((tmp_path / "policy.json").read_text())["inputs"][1]["fields"] == [
        "vx", "vy", "vz", "roll", "pitch"]


def test_flight_replay_writes_the_policys_commands_beside_the_logged(bag: Path,
                                                                    tmp_path: Path) -> None:
    _policy, onnx = _tiny_policy(tmp_path)
    assert main(["flight", "replay", str(bag), "--policy", str(onnx), "--out",
                 str(tmp_path / "r")]) == 0
    rows = (tmp_path / "r" / "commands.csv").read_text().splitlines()
    assert len(rows) == STEPS + 1 and rows[0].startswith("t_s,policy_roll_cmd")
    assert "logged_thrust_cmd" in rows[0] and "expert_thrust_cmd" in rows[0]
    report = json.loads((tmp_path / "r" / "replay.json").read_text())
    # the expert flew this log: its replayed commands are the logged ones
    assert report["logged_mae"] == pytest.approx(report["expert_mae"], abs=1e-9)


@pytest.mark.slow
def test_export_of_a_policys_flight_has_no_plan(tmp_path: Path) -> None:
    _policy, onnx = _tiny_policy(tmp_path)
    out = tmp_path / "flown"
    assert main(["flight", "export", str(out), "--steps", "6", "--camera", str(CAMERA),
                 "--world", "unlit", "--policy", str(onnx)]) == 0
    log = read_log(out)
    assert log.plan is None and log.command is not None and len(log.command) == 6

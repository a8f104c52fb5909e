"""The robustness envelope: bad levels refused naming the field, perturbations that reach the
simulator (and leave the expert's design nominal), resume, and a report that regenerates byte for
byte from the records."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from helpers import record_flights, seeds_flown, short

from tubeaug.cli import main
from tubeaug.configs import apply_overrides, load_config, preset_names
from tubeaug.envs.task import build_task
from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import eval_seeds
from tubeaug.experiments.envelope import (
    ENVELOPE_FILE,
    FLIGHT_FAMILIES,
    EnvelopeConfig,
    EnvelopeGrid,
    EnvelopeLevels,
    EnvelopeRecord,
    EnvelopeTask,
    level_overrides,
    perturbed_flight,
    perturbed_task,
    run_envelope,
    run_envelope_task,
)
from tubeaug.experiments.envelope_report import make_envelope_report
from tubeaug.io import write_json
from tubeaug.learning.networks.policy import PolicyConfig, StatePolicy, save_policy
from tubeaug.runner.grid import read_records

TASK = short(2.0)  # 20 control steps


def _cfg(out: Path, **kw: object) -> EnvelopeConfig:
    base = dict(out=out, families=("wind", "mass"), eval_episodes=2, task=TASK, workers=1,
                levels=EnvelopeLevels(wind=(0.0, 0.25), mass=(0.0, 0.2)))
    base.update(kw)
    return EnvelopeConfig(**base)  # type: ignore[arg-type]


@pytest.mark.parametrize(("field", "levels"), [
    ("levels.mass", {"mass": (-1.2,)}),
    ("levels.mass", {"mass": (1.5,)}),  # heavier than the thrust limits can hover
    ("levels.drag", {"drag": (0.0,)}),
    ("levels.noise", {"noise": (-0.5,)}),
    ("levels.wind", {"wind": (0.8,)}),  # above what the thrust limits can balance
    ("levels.wind_period", {"wind_period": (0.0,)}),
    ("levels.wind_period", {"wind_period": (0.25,)}),  # not a multiple of dt
    ("levels.attitude_tau", {"attitude_tau": (-1.0,)}),
])
def test_levels_the_model_cannot_fly_are_refused_naming_the_field(
        field: str, levels: dict[str, tuple[float, ...]]) -> None:
    with pytest.raises(ConfigError) as err:
        EnvelopeConfig(levels=EnvelopeLevels(**levels))  # type: ignore[arg-type]
    assert err.value.field == field


def test_a_missing_policy_is_refused_before_work(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path / "env", policies={"bc": tmp_path / "nowhere.pt"})
    with pytest.raises(ConfigError) as err:
        run_envelope(cfg, say=lambda _m: None)
    assert err.value.field == "policies.bc"
    assert not (tmp_path / "env").exists()


@pytest.mark.parametrize("family", FLIGHT_FAMILIES)
def test_each_family_is_dotted_overrides_of_the_flight_config(family: str) -> None:
    flight = TASK.flight
    level = EnvelopeLevels().of(family)[-1]
    overrides = level_overrides(flight, family, level)
    perturbed, _scale = perturbed_flight(flight, family, level)
    assert overrides and perturbed != flight
    # apply_overrides checks every path against the fields before it builds: each is a real one
    assert apply_overrides(flight, overrides, f"levels.{family}") == perturbed
    for path, value in overrides.items():
        node: object = perturbed
        for part in path.split("."):
            node = getattr(node, part)
        assert node == (tuple(value) if isinstance(value, list) else value), path
    with pytest.raises(ConfigError) as err:
        apply_overrides(flight, {**overrides, "vehicle.nope": 1.0}, f"levels.{family}")
    assert err.value.field == f"levels.{family}.vehicle.nope"


def test_perturbations_reach_the_simulator_and_the_design_stays_nominal() -> None:
    task = build_task(TASK)
    seeds = eval_seeds(1)
    calm = perturbed_task(task, "wind", 0.0)
    assert calm.design is task.design and calm.plant == task.plant
    ep = calm.fly([calm.new_expert()], seeds, "noise+wind")[0]
    assert np.all(ep.wind == 0.0)  # level 0: no wind force at all
    gust = perturbed_task(task, "wind", 0.25)
    ep = gust.fly([gust.new_expert()], seeds, "noise+wind")[0]
    np.testing.assert_allclose(np.linalg.norm(ep.wind, axis=1),
                               0.25 * task.flight.vehicle.weight)  # exactly L m g
    nominal = task.fly([task.new_expert()], seeds, "noise")[0]
    same = perturbed_task(task, "mass", 0.0).fly([task.new_expert()], seeds, "noise")[0]
    np.testing.assert_array_equal(same.x, nominal.x)
    heavy_task = perturbed_task(task, "mass", 0.2)
    heavy = heavy_task.fly([task.new_expert()], seeds, "noise")[0]
    assert heavy_task.flight.vehicle.mass == pytest.approx(1.2 * task.flight.vehicle.mass)
    # an unmodelled payload sags: the thrust map is calibrated for the model's mass
    assert heavy.x[5:, 2].mean() < nominal.x[5:, 2].mean() - 1e-3
    for family, level in (("drag", 2.0), ("attitude_tau", 0.3), ("noise", 1.5)):
        other = perturbed_task(task, family, level).fly([task.new_expert()], seeds, "noise")[0]
        assert not np.array_equal(other.x, nominal.x), family


def test_a_tiny_envelope_runs_resumes_and_its_report_regenerates(tmp_path: Path) -> None:
    policy = save_policy(StatePolicy(PolicyConfig(hidden=(16, 16))), tmp_path / "tiny.pt")
    out = tmp_path / "env"
    cfg = _cfg(out, policies={"untrained": policy}, families=("wind",))
    records = run_envelope(cfg, say=lambda _m: None)
    assert len(records) == 4 and (out / ENVELOPE_FILE).is_file()
    by = {(r.method, r.level): r for r in records}
    for level in (0.0, 0.25):
        expert = by["expert", level]
        assert expert.metrics.policy.episodes == 2 and expert.metrics.expert == \
            expert.metrics.policy
        # the policy's expert column is the expert's own row (same seeds, same plant)
        shadow = by["untrained", level].metrics.expert
        assert (shadow.outcomes, shadow.stage_cost, shadow.pos_mse) == (
            expert.metrics.policy.outcomes, expert.metrics.policy.stage_cost,
            expert.metrics.policy.pos_mse)
        rate, lo, hi = by["untrained", level].success
        assert lo <= rate <= hi and sum(by["untrained", level].metrics.policy.outcomes.values()) \
            == 2
    lines: list[str] = []
    again = run_envelope(cfg, say=lines.append)  # resume: nothing left to run
    assert any("0 job(s) to run, 4 finished earlier" in m for m in lines)
    assert again == records
    # more levels and families may be added; only their jobs run
    lines.clear()
    grown = _cfg(out, policies={"untrained": policy}, families=("wind", "mass"),
                 levels=EnvelopeLevels(wind=(0.0, 0.25), mass=(0.2,)))
    run_envelope(grown, say=lines.append)
    assert any("2 job(s) to run, 4 finished earlier" in m for m in lines)
    # a changed protocol is refused, naming the field
    with pytest.raises(ConfigError, match="eval_episodes"):
        run_envelope(dataclasses.replace(grown, eval_episodes=3), say=lambda _m: None)
    stored = dataclasses.replace(grown, out=out)
    assert len(read_records(stored.record_paths(), EnvelopeRecord)) == 6
    make_envelope_report(out)
    names = ["table.md", "table.csv", "report.md", "envelope_wind.png", "envelope_wind.svg",
             "envelope_mass.png", "envelope_mass.svg"]
    first = {n: (out / n).read_bytes() for n in names}
    assert "W bound" in (out / "envelope_wind.svg").read_text()
    for n in names:
        (out / n).unlink()
    assert main(["report", str(out)]) == 0  # the report command finds envelope.json
    assert {n: (out / n).read_bytes() for n in names} == first
    table = first["table.csv"].decode().splitlines()
    assert table[0].startswith("family,level,method") and len(table) == 7


def test_the_envelope_flies_the_seed_block_it_names_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    flights = record_flights(monkeypatch)
    for block in ("validation", "test"):
        cfg = _cfg(tmp_path / block, families=("wind",), levels=EnvelopeLevels(wind=(0.25,)),
                   seed_block=block)
        record = run_envelope_task(EnvelopeTask(cfg, "expert", "wind", 0.25, None, None))
        assert record.seed_block == block
        assert seeds_flown(flights, "RTMPCExpert") == set(eval_seeds(2, block))
        flights.clear()
        grid = EnvelopeGrid(cfg)
        grid.write_protocol()
        write_json(grid.cfg.record_path("expert", "wind", 0.25), record)
        first, last = eval_seeds(2, block)
        assert (f"2 episodes per (method, family, level) on the {block} seed block (seeds "
                f"{first}–{last}) every method shares") in make_envelope_report(
                    grid.out).read_text()
    with pytest.raises(ConfigError, match="seed_block"):  # a folder flies one block
        run_envelope(_cfg(tmp_path / "test", families=("wind",),
                          levels=EnvelopeLevels(wind=(0.25,))), say=lambda _m: None)
    with pytest.raises(ConfigError) as err:
        _cfg(tmp_path, seed_block="tset")
    assert err.value.field == "seed_block"


def test_the_cli_refuses_a_bad_level_with_one_line(capsys: pytest.CaptureFixture[str],
                                                   tmp_path: Path) -> None:
    code = main(["envelope", "--out", str(tmp_path / "e"), "--levels.drag", "0", "1"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "levels.drag" in err[0]


def test_every_envelope_preset_loads_at_the_default_size() -> None:
    names = preset_names("envelope")
    assert "standard" in names
    for name in names:
        assert load_config(EnvelopeConfig, "envelope", name).preset == name
    std = load_config(EnvelopeConfig, "envelope", "standard")
    assert std.eval_episodes == 20 and len(std.policies) == 3 and len(std.families) >= 5
    assert all(len(std.levels.of(f)) >= 4 for f in std.families)
    assert len(std.levels.wind) >= 5 and max(std.levels.wind) >= 0.3

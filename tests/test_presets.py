"""Every shipped preset loads, the presets keep the sizes the documentation promises, and
preset inheritance (``base:``) merges, overrides and refuses as the loader documents."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from tubeaug.cli import main
from tubeaug.configs import PRESET_DIR, load_config, merge, preset_names
from tubeaug.errors import ConfigError
from tubeaug.experiments.envelope import EnvelopeConfig
from tubeaug.experiments.learn import LearnConfig
from tubeaug.experiments.study import StudyConfig
from tubeaug.experiments.sweep_config import SweepConfig

KINDS = {"learn": LearnConfig, "sweep": SweepConfig, "study": StudyConfig}


@pytest.mark.parametrize("prefix", sorted(KINDS))
def test_every_shipped_preset_loads(prefix: str) -> None:
    names = preset_names(prefix)
    assert names, prefix
    for name in names:
        cfg = load_config(KINDS[prefix], prefix, name)
        assert cfg.preset == name, (prefix, name)


def test_the_standard_sweep_reaches_the_baselines_90_percent_points() -> None:
    std = load_config(SweepConfig, "sweep", "standard")
    assert len(std.seeds) >= 3 and std.run.eval_episodes == 20
    for m in ("bc", "dagger", "dr+bc", "dr+dagger"):
        sched = std.schedule(m)
        assert sched.rounds * sched.demos_per_round >= 40, m
    for aug in ("vsa-100", "sa-100"):
        for il in ("bc", "dagger"):
            assert std.schedule(f"{aug}+{il}").rounds == 2, (aug, il)


def test_the_reconstruction_preset_runs_the_whole_chain() -> None:
    cfg = load_config(LearnConfig, "learn", "reconstruction")
    assert cfg.tube_images.kind == "reconstruction"
    assert cfg.compare_true_room and cfg.methods[0].startswith("vsa-")
    quick = load_config(LearnConfig, "learn", "quick")
    assert quick.methods[0] == "vsa-100+bc" and quick.run.train.batch_size == 32
    # its headline rests on 100 test-block episodes per domain, the baselines on validation
    assert (quick.run.eval_episodes, quick.run.test_episodes) == (20, 100)
    # the main job is the chain; the true-room variant is one preset away
    assert quick.tube_images.kind == "reconstruction" and quick.run.train.photometric is not None
    true_room = load_config(LearnConfig, "learn", "true_room")
    assert true_room.tube_images.kind == "true"


def test_the_expert_label_example_is_the_quick_job_with_expert_labels() -> None:
    """The comparison runs at the main job's budget: only the labels (and its name) differ."""
    path = Path(__file__).resolve().parents[1] / "examples/configs/learn_expert_labels.yaml"
    cfg = load_config(LearnConfig, "learn", None, path)
    quick = load_config(LearnConfig, "learn", "quick")
    assert cfg.run.tube_label == "expert" and quick.run.tube_label == "ancillary"
    assert dataclasses.replace(cfg, preset=quick.preset, out=quick.out,
                               run=dataclasses.replace(cfg.run, tube_label="ancillary")) == quick


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def learn(path: Path) -> LearnConfig:
    return load_config(LearnConfig, "learn", config=path)


def test_the_true_room_preset_is_the_fast_one_without_the_reconstruction() -> None:
    fast = load_config(LearnConfig, "learn", "fast")
    true_room = load_config(LearnConfig, "learn", "true_room")
    assert (PRESET_DIR / "learn_true_room.yaml").read_text().count("\nbase: fast\n") == 1
    assert dataclasses.replace(true_room, preset="fast", out=fast.out,
                               tube_images=fast.tube_images) == fast


def test_the_main_job_is_the_fast_one_with_the_light_step_loss_over_96_epochs() -> None:
    """Only the training length, the loss on the state head and how the steps use the two
    cores (one thread and the next batch prepared beside it) differ from --preset fast."""
    quick = load_config(LearnConfig, "learn", "quick")
    fast = load_config(LearnConfig, "learn", "fast")
    assert (PRESET_DIR / "learn_quick.yaml").read_text().count("\nbase: fast\n") == 1
    loss = quick.run.train.consistency
    assert loss is not None and (loss.weight, loss.u, loss.state) == (1.0, False, True)
    assert fast.run.train.consistency is None
    assert (quick.run.train.epochs, fast.run.train.epochs) == (96, 48)
    assert (quick.run.train.threads, quick.run.train.prefetch) == (1, True)
    assert (fast.run.train.threads, fast.run.train.prefetch) == (2, False)
    train = dataclasses.replace(quick.run.train, epochs=48, consistency=None, threads=2,
                                prefetch=False)
    assert dataclasses.replace(quick, preset="fast", out=fast.out,
                               run=dataclasses.replace(quick.run, train=train)) == fast


def test_the_presets_in_other_worlds_keep_the_design_of_their_records() -> None:
    """The chain in other worlds (concrete, pitch, the true room, ideal cameras, the
    reconstruction comparison) derives from --preset fast, whose design made their records."""
    for name in ("concrete", "ideal", "pitch", "reconstruction", "true_room"):
        text = (PRESET_DIR / f"learn_{name}.yaml").read_text()
        assert text.count("\nbase: fast\n") == 1, name
        assert load_config(LearnConfig, "learn", name).run.train.consistency is None, name


def test_an_override_of_a_nested_field_keeps_the_rest_of_its_section(tmp_path: Path) -> None:
    write(tmp_path / "base.yaml", "methods: [bc, dagger]\nseed: 3\n"
          "run: {rounds: 2, train: {epochs: 3, batch_size: 8, lr: 0.01}}\n")
    cfg = learn(write(tmp_path / "child.yaml",
                      "base: base.yaml\nmethods: [bc]\nrun: {train: {epochs: 5}}\n"))
    assert (cfg.run.train.epochs, cfg.run.train.batch_size, cfg.run.train.lr) == (5, 8, 0.01)
    assert cfg.run.rounds == 2 and cfg.seed == 3
    assert cfg.methods == ("bc",)  # a list replaces, it does not extend


def test_null_sets_a_field_to_none(tmp_path: Path) -> None:
    write(tmp_path / "base.yaml", "run: {tube_scale: 1.5, train: {photometric: {p: 0.5}}}\n")
    assert learn(tmp_path / "base.yaml").run.train.photometric is not None
    cfg = learn(write(tmp_path / "child.yaml", "base: base.yaml\n"
                      "run: {tube_scale: null, train: {photometric: null}}\n"))
    assert cfg.run.tube_scale is None and cfg.run.train.photometric is None
    # the old key that said "don't reconstruct" still reads, over a base in today's layout
    old = learn(write(tmp_path / "old.yaml", "base: quick\nreconstruct: null\n"))
    assert old.tube_images.kind == "true"


def test_a_chain_resolves_through_files_and_a_preset_name(tmp_path: Path) -> None:
    write(tmp_path / "a.yaml", "base: quick\nseed: 7\n")
    write(tmp_path / "sub" / "b.yaml", "base: ../a.yaml\nrun: {train: {epochs: 2}}\n")
    cfg = learn(write(tmp_path / "sub" / "c.yaml", "base: b.yaml\nout: elsewhere\n"))
    quick = load_config(LearnConfig, "learn", "quick")
    expected = dataclasses.replace(
        quick, seed=7, out=Path("elsewhere"),
        run=dataclasses.replace(quick.run, train=dataclasses.replace(quick.run.train, epochs=2)))
    assert cfg == expected


def test_a_mapping_valued_field_replaces_instead_of_merging(tmp_path: Path) -> None:
    child = write(tmp_path / "env.yaml", "base: standard\npolicies: {bc: runs/learn/bc}\n")
    cfg = load_config(EnvelopeConfig, "envelope", config=child)
    assert cfg.policies == {"bc": Path("runs/learn/bc")}
    assert cfg.levels == load_config(EnvelopeConfig, "envelope", "standard").levels
    assert merge({"a": {"x": 1, "y": 2}}, {"a": {"y": 3}}) == {"a": {"x": 1, "y": 3}}


def one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err


def test_a_cycle_is_refused_naming_the_file(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    write(tmp_path / "a.yaml", "base: b.yaml\n")
    write(tmp_path / "b.yaml", "base: a.yaml\n")
    err = one_line_error(["learn", "--config", str(tmp_path / "a.yaml")], capsys)
    assert str(tmp_path / "a.yaml") in err and "base cycle: a.yaml -> b.yaml -> a.yaml" in err
    write(tmp_path / "self.yaml", "base: ./self.yaml\n")
    with pytest.raises(ConfigError, match="base cycle: self.yaml -> self.yaml"):
        learn(tmp_path / "self.yaml")


def test_an_unknown_key_in_an_override_is_refused_with_its_dotted_path(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    child = write(tmp_path / "child.yaml", "base: quick\nrun: {train: {epochz: 3}}\n")
    with pytest.raises(ConfigError) as info:
        learn(child)
    assert info.value.field == "run.train.epochz" and "unknown field" in info.value.reason
    err = one_line_error(["learn", "--config", str(child)], capsys)
    assert "run.train.epochz: unknown field" in err and f"(in {child})" in err


def test_a_missing_base_is_refused_naming_the_file(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    child = write(tmp_path / "child.yaml", "base: nope.yaml\n")
    err = one_line_error(["learn", "--config", str(child)], capsys)
    assert f"{child}: base 'nope.yaml': no such file" in err
    named = write(tmp_path / "named.yaml", "base: nope\n")
    with pytest.raises(ConfigError, match="base 'nope': unknown learn preset; available: "
                                          "concrete, fast, ideal, paper, pitch, quick"):
        learn(named)


def test_a_base_of_another_kind_is_refused(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    shipped = write(tmp_path / "shipped.yaml", f"base: {PRESET_DIR / 'sweep_quick.yaml'}\n")
    err = one_line_error(["learn", "--config", str(shipped)], capsys)
    assert f"{shipped}: base sweep_quick.yaml is a sweep preset, not a learn one" in err
    write(tmp_path / "sweepish.yaml", "seeds: [0, 1]\nbackend: local\n")
    own = write(tmp_path / "own.yaml", "base: sweepish.yaml\n")
    with pytest.raises(ConfigError, match="is not a learn config: backend, seeds not fields "
                                          "of LearnConfig"):
        learn(own)


def test_a_malformed_yaml_file_is_one_line_with_its_position(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path / "bad.yaml", "seed: 0\nrun: {rounds: 1\nout: x\n")
    err = one_line_error(["learn", "--config", str(bad)], capsys)
    assert f"{bad} is not valid YAML: line 3, column " in err
    write(tmp_path / "list.yaml", "- 1\n- 2\n")
    child = write(tmp_path / "child.yaml", "base: list.yaml\n")
    err = one_line_error(["learn", "--config", str(child)], capsys)
    assert "list.yaml: expected a mapping of fields, got list" in err


@pytest.mark.parametrize("style", ["pitch", "concrete"])
def test_the_texture_poor_presets_are_the_fast_job_in_another_room(style: str) -> None:
    fast = load_config(LearnConfig, "learn", "fast")
    cfg = load_config(LearnConfig, "learn", style)
    assert cfg.world.style == style and cfg.world.lighting == fast.world.lighting
    assert dataclasses.replace(cfg, preset=fast.preset, out=fast.out,
                               world=fast.world) == fast

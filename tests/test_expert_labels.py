"""Tube samples labelled by the expert's own QP: facts about those labels against the
demonstration, the ancillary law and the expert's fallback."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import short_task

from tubeaug.agent import Observation
from tubeaug.errors import ConfigError
from tubeaug.experiments.rounds import RunConfig, _augment_and_store
from tubeaug.learning.data.store import dataset_info, read_samples
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw, sample_tube, tube_augment
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.imitation.expert_labels import ExpertLabeller
from tubeaug.learning.imitation.methods import Method

MARGIN = 1e-6  # a bound closer than this to the solution counts as active


@pytest.fixture(scope="module")
def setup():
    return short_task(4.0)  # 40 steps


@pytest.fixture(scope="module")
def flown(setup):
    demos, episodes = collect(setup, "noise", [5])
    return demos[0], episodes[0]


@pytest.fixture(scope="module")
def demo(flown):
    return flown[0]


@pytest.fixture()
def law(setup):
    return TubeLaw.of_design(setup.design, ExpertLabeller(setup.new_expert()))


def _tube_constraint_inactive(setup, demo) -> np.ndarray:
    """Per step, whether the demonstration's QP left x_hat - x_bar_0 strictly inside its box."""
    qp, z = setup.new_expert().qp, setup.design.initial_box
    inactive = np.zeros(len(demo), dtype=bool)
    for t in range(len(demo)):
        sol = qp.solve(demo.x_hat[t], demo.reference[t])
        assert sol.ok
        np.testing.assert_allclose(sol.z[:8], demo.x_bar[t], atol=1e-9)  # the stored centre
        e = demo.x_hat[t] - sol.z[:8]
        inactive[t] = min((e - z.lower).min(), (z.upper - e).min()) > MARGIN
    return inactive


def test_the_expert_label_at_the_demonstrations_estimate_is_its_own_label(demo, law) -> None:
    """A sample at the estimate x_hat_t the demonstration's expert used is labelled with the
    command that expert gave, demo.u[t], at every step (the replayed plans are its plans)."""
    u = np.stack([law.expert.label(demo, t, demo.x_hat[t][None])[0] for t in range(len(demo))])
    np.testing.assert_allclose(u, demo.u, rtol=0, atol=1e-9)
    assert law.expert.stats.labels == len(demo) and law.expert.stats.fallbacks == 0
    # each step replays the one before it once: the plans carry over from call to call
    assert law.expert.stats.replayed == len(demo) - 1


def test_inside_the_tube_where_the_tube_constraint_is_inactive_the_labels_agree(
        setup, demo, law) -> None:
    """Where the demonstration's QP did not touch its initial constraint, x_bar_t stays feasible
    and optimal for every sample in x_bar_t + Z: the expert label is the ancillary one. Where
    it did, the expert re-plans and the labels can differ (measured here: 22 % of the samples
    differ, by up to 0.039 rad of roll command); every expert label lies in U."""
    d = setup.design
    np.testing.assert_array_equal(d.sampling_tube.z.upper, d.initial_box.upper)  # premise
    inactive = _tube_constraint_inactive(setup, demo)
    assert 10 <= inactive.sum() < len(demo)  # both kinds of step occur
    cfg = AugmentConfig(samples_per_step=20, seed=3, tube_scale=1.0)
    anc = tube_augment(demo, law, cfg)
    exp = tube_augment(demo, law, AugmentConfig(samples_per_step=20, seed=3, label="expert"))
    assert law.expert.stats.fallbacks == 0  # inside the tube the QP is always feasible
    assert np.all(exp.u >= d.U.lower - 1e-6) and np.all(exp.u <= d.U.upper + 1e-6)
    same = inactive[anc.source_step]
    np.testing.assert_allclose(exp.u[same], anc.u[same], rtol=0, atol=1e-6)
    gap = np.abs(exp.u[~same] - anc.u[~same]).max(axis=1)
    assert 0 < gap.max() < 0.05


def _binds(setup, qp, z) -> bool:
    """Whether a plan z touches U_bar (inputs) or X_bar / X_N (states 1..N)."""
    d, n = setup.design, setup.horizon
    u = z[8:].reshape(n, 3)
    x = (qp.A_con @ z).reshape(n, 8)
    lo = np.vstack([np.tile(d.X_bar.lower, (n - 1, 1)), d.X_N.lower])
    hi = np.vstack([np.tile(d.X_bar.upper, (n - 1, 1)), d.X_N.upper])
    return bool((u - d.U_bar.lower < MARGIN).any() or (d.U_bar.upper - u < MARGIN).any()
                or (x - lo < MARGIN).any() or (hi - x < MARGIN).any())


def test_outside_the_tube_the_labels_agree_wherever_no_plan_touches_a_constraint(
        setup, demo, law) -> None:
    """With the DARE terminal weight, the QP's u_bar_0 is the LQR law K x_bar_0 plus the
    reference's feed-forward wherever no constraint of the plan binds: moving x_bar_0 leaves
    u_bar_0 + K (x - x_bar_0) unchanged. So where neither the demonstration's plan nor the
    sample's re-planned one touches X_bar or U_bar, the ancillary law's extrapolation outside
    the tube is the expert's command."""
    d = setup.design
    qp = setup.new_expert().qp
    steps = [t for t in range(len(demo))
             if not _binds(setup, qp, qp.solve(demo.x_hat[t], demo.reference[t]).z)]
    x = sample_tube(demo.x_bar[steps], TubeLaw.of_design(d), 10, np.random.default_rng(0), 1.5)
    outside, checked = 0, 0
    for k, t in enumerate(steps):
        exp = law.expert.label(demo, t, x[k])
        anc = law.label(x[k], demo.x_bar[t], demo.u_bar[t])
        for i, xi in enumerate(x[k]):
            sol = qp.solve(xi, demo.reference[t])
            if not sol.ok or _binds(setup, qp, sol.z):
                continue
            checked += 1
            outside += bool((np.abs(xi - demo.x_bar[t]) > d.initial_box.upper).any())
            np.testing.assert_allclose(exp[i], anc[i], rtol=0, atol=1e-9)
    assert outside >= 20 and checked >= outside


def test_where_the_qp_fails_the_label_is_the_expert_fallback(setup, flown, law) -> None:
    """A state the QP cannot start from (10 m above the ceiling) is labelled as the expert acts
    on a failed QP: its plan of the step before, shifted by one step, and the ancillary law
    about it (the plans from a fresh expert replaying the episode)."""
    demo, ep = flown
    expert = setup.new_expert()
    for t in range(ep.n_steps):
        obs = Observation(t_index=t, o=ep.o[t], reference=setup.windows[t])
        if t == 0:
            expert.reset(obs)
        expert.act(obs)
    rec = expert.record()
    d = setup.design
    for t in (1, 17, len(demo) - 1):
        x = demo.x_bar[t] + np.array([0, 0, 10.0, 0, 0, 0, 0, 0])
        u = law.expert.label(demo, t, x[None])[0]
        xp, up = rec.x_bar_plan[t - 1][1], rec.u_bar_plan[t - 1][1]
        np.testing.assert_allclose(u, np.clip(up + d.K @ (x - xp), d.U.lower, d.U.upper),
                                   rtol=0, atol=1e-9)
    assert law.expert.stats.fallbacks == 3 and law.expert.stats.labels == 3


def test_ancillary_labels_are_the_default_and_draw_the_same_states(demo, law) -> None:
    """The default draws exactly the samples of the sampler before the option: the seeded
    uniform stream, block by block, x+ = x_bar + s (lo + u01 (hi - lo)), the ancillary law;
    expert labels draw the same states and change only the labels."""
    assert AugmentConfig().label == "ancillary" and RunConfig().tube_label == "ancillary"
    cfg = AugmentConfig(samples_per_step=10, seed=3, steps_per_block=7, tube_scale=1.5)
    base = tube_augment(demo, law, cfg)
    rng = np.random.default_rng(np.random.SeedSequence([3, demo.seed]))
    xs, us = [], []
    for start in range(0, len(demo), 7):
        t = np.arange(start, min(start + 7, len(demo)))
        u01 = rng.random((len(t), 10, 8))
        lo, hi = 1.5 * law.z_lower, 1.5 * law.z_upper
        x = (demo.x_bar[t][:, None] + lo + u01 * (hi - lo)).astype(np.float32).astype(float)
        u = demo.u_bar[t][:, None] + (x - demo.x_bar[t][:, None]) @ law.K.T
        xs.append(x.reshape(-1, 8))
        us.append(np.clip(u, law.u_lower, law.u_upper).reshape(-1, 3))
    np.testing.assert_array_equal(base.x_target, np.concatenate(xs).astype(np.float32))
    np.testing.assert_array_equal(base.u, np.concatenate(us).astype(np.float32))
    expert = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=3,
                                                   steps_per_block=7, tube_scale=1.5,
                                                   label="expert"))
    for name in ("x_target", "other", "reference", "source_step"):
        np.testing.assert_array_equal(getattr(expert, name), getattr(base, name))
    assert not np.array_equal(expert.u, base.u)


def test_a_bad_label_is_a_config_error_naming_the_field(setup, demo) -> None:
    with pytest.raises(ConfigError, match=r"run\.tube_label"):
        RunConfig(tube_label="lqr")
    with pytest.raises(ConfigError, match=r"augment\.label"):
        AugmentConfig(label="Expert")
    with pytest.raises(ConfigError, match=r"augment\.label.*expert labels need the expert"):
        tube_augment(demo, TubeLaw.of_design(setup.design), AugmentConfig(label="expert"))


@pytest.mark.parametrize("label", ["ancillary", "expert"])
def test_the_run_config_labels_the_rounds_samples_and_the_dataset_records_it(
        setup, demo, tmp_path, label) -> None:
    """``run.tube_label`` reaches the round's augmentation (seed 2 * 1000 + round 1) and the
    dataset's config records it when it is not the default (as ``tube_scale`` when set)."""
    cfg = RunConfig(tube_scale=1.5, tube_label=label)
    path = tmp_path / "data.h5"
    n, stats = _augment_and_store(Method.parse("sa-3+bc"), 2, 1, setup, cfg, [demo], path, None,
                                  fill=cfg.fill_unseen)
    stored = read_samples(path)
    law = TubeLaw.of_design(setup.design, ExpertLabeller(setup.new_expert()))
    want = tube_augment(demo, law, AugmentConfig(samples_per_step=3, seed=2001,
                                                 steps_per_block=cfg.steps_per_block,
                                                 tube_scale=1.5, label=label))
    np.testing.assert_array_equal(np.concatenate([b.u for b in stored]), want.u)
    np.testing.assert_array_equal(np.concatenate([b.x_target for b in stored]), want.x_target)
    config = dataset_info(path).config
    assert config["tube_scale"] == 1.5 and config.get("tube_label") == (
        None if label == "ancillary" else "expert")
    assert n == 3 * len(demo)
    assert (stats is None) == (label == "ancillary")
    if stats is not None:
        assert stats.labels == n and stats.fallbacks == law.expert.stats.fallbacks

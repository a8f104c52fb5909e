"""The ``report.md`` of a sweep: configuration, job status, Tables I-III beside the paper's,
Figures 4-6, and the definitions behind every number."""

from __future__ import annotations

from typing import Any

from tubeaug.experiments.records import SweepRecord
from tubeaug.experiments.results import MethodResults

PAPER_T2 = """| | pos. noise | pos. noise+wind | vel. noise | vel. noise+wind |
|---|---|---|---|---|
| DAgger+VSA-100 (paper) | 0.332 | 0.593 | 0.579 | 0.626 |
| expert (paper) | 0.256 | 0.562 | 0.563 | 0.598 |"""

PAPER_T3 = """| who | setup | mean [ms] | std [ms] | min [ms] | max [ms] |
|---|---|---|---|---|---|
| expert (paper) | CVXPY | 15.70 | 13.37 | 7.37 | 76.56 |
| policy (paper) | PyTorch | 0.89 | 0.03 | 0.84 | 1.02 |"""


def _config_lines(sweep: SweepRecord) -> list[str]:
    c = sweep.config
    run, train = c.run, c.run.train
    aug, base = c.augmented, c.baselines
    duration = c.task.trajectory.duration
    return [
        f"- preset `{c.preset}`; methods {', '.join(sweep.methods)}; seeds "
        f"{', '.join(map(str, sweep.seeds))}",
        f"- VSA/SA: M = {aug.rounds} rounds of K = {aug.demos_per_round} demonstration(s),"
        f" trained incrementally; others: M = {base.rounds}, K = {base.demos_per_round}, "
        "trained from scratch on all data so far",
        f"- training: {train.epochs} epochs, batch {train.batch_size}, Adam lr "
        f"{train.lr}; evaluation: {run.eval_episodes} episodes per deployment domain on "
        f"seeds shared by all methods and the expert; episodes of {duration:g} s in steps of "
        f"{c.task.flight.dt} s along the {c.task.trajectory.kind} reference"
        + (f" ({c.task.trajectory.waypoints})" if c.task.trajectory.waypoints else ""),
    ]


def _status_lines(methods: list[MethodResults]) -> list[str]:
    lines = []
    n_ok = sum(len(m.finished) for m in methods)
    n_fail = sum(len(m.failed) for m in methods)
    n_miss = sum(len(m.missing) for m in methods)
    lines.append(f"Jobs: {n_ok} finished, {n_fail} failed, {n_miss} not run (or still running)."
                 " Failed and missing jobs are left out of every statistic.")
    for m in methods:
        for seed, job in sorted(m.failed.items()):
            err = job.error
            msg = err.message.splitlines()[0][:200] if err is not None and err.message else ""
            lines.append(f"- **FAILED** `{m.name}` seed {seed}: "
                         f"{err.type if err else 'unknown'}: {msg} "
                         f"(after {len(job.rounds)} finished round(s); see "
                         f"`{m.name}/seed_{seed}/job.json`)")
    return lines


def report_markdown(sweep: SweepRecord, methods: list[MethodResults], tables: dict[str, str],
                    best_vsa: str | None, fig6: dict[str, Any] | None) -> str:
    """The report's text; ``tables`` holds the Markdown of t1, t2, t3 and paper."""
    fig6_text = ("No trajectory file found (no finished job)." if fig6 is None else
                 f"Best method `{fig6['method']}` (seed {fig6['seed']}) on the first noise+wind "
                 f"evaluation episode (seed {fig6['episode']}): {fig6['outcome']}; the expert on "
                 f"the same episode: {fig6['expert_outcome']}.\n\n"
                 "![Figure 6](figure_6.png)\n\n![Figure 6, expert](figure_6_expert.png)")
    parts = [
        "# Evaluation report (paper SV-C/D)", "",
        *_config_lines(sweep), "", *_status_lines(methods), "",
        "## Table I: robustness, performance, demonstration efficiency", "",
        "Final round, mean over seeds with the 95 % confidence interval (Student t) in "
        "parentheses (success intervals shown clipped to [0, 100]; raw in `table_1.csv`; "
        "expert gap over the seeds that have one). *easy*: no disturbances during collection "
        "(not DR); *safe*: no constraint violation during collection in any round of any "
        "seed; *demos*: demonstrations collected by the final round; *demos ≥90 %*: "
        "demonstrations at the first round whose seed-mean success rate is at least 90 % "
        "(\"-\": never).", "",
        tables["t1"], "",
        "### Beside the paper's Table I (ours / paper)", "",
        "The paper evaluates baselines after 150 demonstrations and VSA after 2; ours after the "
        "demonstrations of the *demos* column above.", "",
        tables["paper"] or "(no method of the paper's table in this sweep)", "",
        "## Table II: tracking error", "",
        f"Position [m²] and velocity [m²/s²] MSE over successful episodes, final round; the "
        f"best tube-augmented method here is `{best_vsa}` (VSA first, as the paper's visuomotor "
        "policy; highest noise+wind success, then noise success, then lowest expert gap); the "
        "expert on the same episodes.", "",
        tables["t2"], "", "The paper:", "", PAPER_T2, "",
        "## Table III: time per action", "",
        "Wall time of each `act()` call during the final-round evaluations (both domains), "
        "pooled over seeds, each evaluation weighted equally. The paper's expert ran CVXPY; ours "
        "runs the condensed QP on DAQP, so the ratio differs from the paper's 17.6x.", "",
        tables["t3"], "", "The paper (Intel i9-10920, two RTX 3090):", "", PAPER_T3, "",
        "## Figure 4: success rate against demonstrations", "",
        "Mean over seeds, shaded: 95 % confidence band. Data: `curves.csv`.", "",
        "![Figure 4](figure_4.png)", "",
        "## Figure 5: success rate against training time", "",
        "x: cumulative time of collection and training up to that round, mean over seeds "
        "(evaluation excluded, as the paper's T_iter), measured on the machine that ran each "
        "job, with the sweep's other jobs running beside it.", "",
        "![Figure 5](figure_5.png)", "",
        "## Figure 6: a trajectory with wind", "", fig6_text, "",
        "## Definitions", "",
        "- success: the true state never leaves X at any physics step and the simulation does "
        "not diverge;",
        "- expert gap: mean over episodes where both the policy and the expert succeed (same "
        "seed) of 100 (J_policy − J_expert) / J_expert, J = Σ‖x − x_des‖²_Q + ‖u‖²_R;",
        "- MSE: per episode the mean over control steps of ‖p − p_des‖² (‖v − v_des‖²), then "
        "the mean over successful episodes.", "",
    ]
    return "\n".join(parts)

"""The ``tubeaug`` command: one entry point, one subcommand per job.

Every option is typed and documented (``tubeaug <command> --help``). Invalid input is reported as
one line naming the field and the reason, with a non-zero exit status and no traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Literal

import tyro
from tyro.extras import SubcommandApp

from tubeaug.errors import ConfigError

app = SubcommandApp()
bench = SubcommandApp()
app.command(bench, name="bench")

Domain = Literal["noise", "noise+wind"]


def _emit(result: dict, as_json: bool, title: str) -> None:
    """Print a flat result dict as one JSON object or as an aligned table."""
    if as_json:
        print(json.dumps(result, sort_keys=True))
        return
    print(title)
    width = max(len(k) for k in result) if result else 0
    for k, v in result.items():
        shown = f"{v:.6g}" if isinstance(v, float) else str(v)
        print(f"  {k:<{width}}  {shown}")


@app.command(name="expert")
def expert_cmd(
    domain: Domain = "noise",
    episodes: int = 20,
    seed: int = 0,
    out: Path | None = None,
    json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
) -> None:
    """Fly the output-feedback RTMPC expert along the figure-eight and report its metrics.

    Args:
        domain: deployment domain: sensing noise only, or noise and wind gusts.
        episodes: number of seeded episodes (episode i uses seed + i).
        seed: seed of the first episode.
        out: folder for the plot of one episode (top view + velocity); none written if omitted.
        json_: print one JSON object instead of a table.
    """
    from tubeaug.eval.expert_run import run_expert_episodes

    result = run_expert_episodes(domain=domain, episodes=episodes, seed=seed, out=out,
                                 progress=not json_)
    _emit(result, json_, f"expert, domain {domain}, {episodes} episodes")


@bench.command(name="expert")
def bench_expert(json_: Annotated[bool, tyro.conf.arg(name="json")] = False,
                 steps: int = 300) -> None:
    """Time the fast expert QP against the CVXPY reference on one closed loop (one process).

    Args:
        json_: print one JSON object.
        steps: closed-loop steps.
    """
    from tubeaug.bench import expert as bexpert
    from tubeaug.bench import sim as bsim

    result = bexpert.run(n_steps=steps)
    result.update(bsim.run())
    _emit(result, json_, "bench expert")


@bench.command(name="sim")
def bench_sim(json_: Annotated[bool, tyro.conf.arg(name="json")] = False) -> None:
    """Simulator throughput: one vehicle, 64 batched, and RotorPy on the same inputs.

    Args:
        json_: print one JSON object.
    """
    from tubeaug.bench import sim as bsim

    _emit(bsim.run(), json_, "bench sim")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tubeaug`` command."""
    try:
        app.cli(prog="tubeaug", args=argv)
    except ConfigError as err:
        print(f"tubeaug: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tubeaug: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A Ray worker node lost in the middle of a sweep: Ray reruns its job on the head node, the job
resumes from its last finished round, and the results equal an undisturbed run's.

The cluster is two nodes on this machine, each started by ``ray start`` in a session of its own
(own temporary folder, free ports, one CPU each), so that a node is exactly the processes of its
session: killing the worker node is SIGKILL to every process of that session (raylet, agents,
the worker process running the job), and the clean-up kills both sessions whatever happens.
The cluster uses Ray's token authentication (the default of current Ray): a token made here
for this cluster only, in a private file that every node and the driver read through
``RAY_AUTH_TOKEN_PATH`` (nothing read from or written to ``~/.ray``); Ray versions without
token authentication ignore it. Linux only (the processes are found in /proc)."""

from __future__ import annotations

import dataclasses
import os
import pickle
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_sweep import jobs_of, report_tables, tiny

import tubeaug
from tubeaug.experiments.records import JOB_FILE, read_job
from tubeaug.experiments.rounds import ROUND_FILE, round_dir
from tubeaug.experiments.sweep import run_sweep
from tubeaug.experiments.sweep_config import RoundSchedule

pytest.importorskip("ray")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")]

START_TIMEOUT_S = 180.0  # one `ray start` on a loaded two-core machine takes 15-30 s
SWEEP_TIMEOUT_S = 420.0
JOB_LINE = re.compile(r"\[(\S+) seed (\d+)\] round (\d+):")
# the sweep's driver: a process of its own, so that a hung sweep can be killed with the cluster
DRIVER = """\
import pickle, sys
from pathlib import Path
from tubeaug.experiments.sweep import run_sweep
config, summary = map(Path, sys.argv[1:])
summary.write_bytes(pickle.dumps(run_sweep(pickle.loads(config.read_bytes()), progress=False)))
"""
# a driver that only joins the cluster
JOIN = """\
import sys
from tubeaug.runner.backends import RayBackend
with RayBackend(sys.argv[1], 1, 1.0, 0.0):
    pass
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _session_members(sid: int) -> list[int]:
    """Pids of the live processes of session ``sid`` (from /proc/PID/stat, field 6)."""
    pids = []
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            with open(f"/proc/{entry.name}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            pids.append(int(entry.name))
    return pids


def _kill_session(sid: int, timeout_s: float = 20.0) -> None:
    """SIGKILL every process of session ``sid`` until none is left (a raylet may start a worker
    while its siblings die)."""
    deadline = time.monotonic() + timeout_s
    while (pids := _session_members(sid)) and time.monotonic() < deadline:
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        time.sleep(0.1)
    assert not _session_members(sid), f"processes of session {sid} survive SIGKILL"


AUTH_ENV = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")


def _make_token(path: Path) -> Path:
    """A fresh token for one cluster, in a file only its owner reads (what
    ``ray get-auth-token --generate`` makes, without touching ``~/.ray``)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(secrets.token_hex(32))
    return path


def _env(token: Path) -> dict[str, str]:
    """The environment of the nodes and the driver: this checkout's package first, one thread
    per process, no usage reporting, no inherited cluster address or token, the cluster's
    token (token authentication on, whatever this Ray's default)."""
    src = str(Path(tubeaug.__file__).resolve().parents[1])
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ADDRESS", *AUTH_ENV)}
    env.update(PYTHONPATH=os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])]),
               OMP_NUM_THREADS="1", RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="token",
               RAY_AUTH_TOKEN_PATH=str(token))
    return env


class Cluster:
    """Ray nodes started here by ``ray start``, each a session of its own under ``root``."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.sessions: dict[str, int] = {}
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        self.token = _make_token(root / "auth_token")

    def start(self, name: str, *, head: bool) -> None:
        ports = {f"--{k}": str(_free_port()) for k in (
            "node-manager-port", "object-manager-port", "dashboard-agent-listen-port",
            "dashboard-agent-grpc-port", "metrics-export-port", "runtime-env-agent-port")}
        if head:
            ports.update({"--port": str(self.port), "--dashboard-port": str(_free_port()),
                          "--ray-client-server-port": str(_free_port())})
        else:
            ports["--address"] = self.address
        args = [sys.executable, "-m", "ray.scripts.scripts", "start",
                *(["--head", "--include-dashboard", "false"] if head else []),
                "--node-ip-address", "127.0.0.1", "--num-cpus", "1",
                "--object-store-memory", "100000000", "--temp-dir", str(self.root / name),
                "--disable-usage-stats", *[x for kv in ports.items() for x in kv]]
        log = self.root / f"{name}.log"
        with open(log, "w") as fh:
            proc = subprocess.Popen(args, env=_env(self.token), stdout=fh,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self.sessions[name] = proc.pid  # the session's id: known before anything can fail
        try:
            rc = proc.wait(timeout=START_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            rc = None
        assert rc == 0, f"ray start {name} gave {rc}:\n{log.read_text()[-3000:]}"

    def kill(self, name: str) -> None:
        _kill_session(self.sessions.pop(name))

    def stop(self) -> None:
        """Kill every node still up (the worker first), all of them even if one resists."""
        survivors = []
        for name in reversed(list(self.sessions)):
            try:
                self.kill(name)
            except AssertionError as err:
                survivors.append(str(err))
        assert not survivors, survivors

    def job_lines(self, name: str) -> list[tuple[str, int, int, int, str]]:
        """(method, seed, round, pid, line) of the job log lines printed by the worker
        processes of node ``name``."""
        out = []
        for path in (self.root / name).glob("session_*/logs/worker-*.out"):
            pid = int(path.stem.rsplit("-", 1)[1])
            for line in path.read_text(errors="replace").splitlines():
                if m := JOB_LINE.search(line):
                    out.append((m[1], int(m[2]), int(m[3]), pid, line))
        return out


@pytest.fixture
def cluster() -> Iterator[Cluster]:
    # short and private: Ray's socket paths under it must stay below the Unix limit (107)
    c = Cluster(Path(tempfile.mkdtemp(prefix="tubeaug-ray-",
                                      dir="/tmp" if os.path.isdir("/tmp") else None)))
    try:
        c.start("head", head=True)
        c.start("worker", head=False)
        yield c
    finally:
        try:
            c.stop()
        finally:
            shutil.rmtree(c.root, ignore_errors=True)


def _has_token_auth() -> bool:
    try:
        from ray._raylet import AuthenticationTokenLoader  # noqa: F401
    except ImportError:
        return False
    return True


def _join_without_token(cluster: Cluster, home: Path) -> subprocess.CompletedProcess[str]:
    """A driver with no token at all (none in its environment, an empty home folder)."""
    home.mkdir()
    env = {k: v for k, v in _env(cluster.token).items() if k != "RAY_AUTH_TOKEN_PATH"}
    env["HOME"] = str(home)
    return subprocess.run([sys.executable, "-c", JOIN, cluster.address], env=env,
                          capture_output=True, text=True, timeout=120)


def _files(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_sweep_survives_the_loss_of_a_ray_worker_node(tmp_path: Path, cluster: Cluster
                                                        ) -> None:
    """The job that Ray puts on the worker node (named by that node's worker logs) runs until
    its first round is finished; then the worker node is killed. The sweep must finish every job
    with no failure; the killed job must be rerun on the head, resume after its finished round
    (left untouched on disk) and give, like every job, the record of an undisturbed local run.
    Before that, a driver without the cluster's token is refused (Ray with token
    authentication)."""
    if _has_token_auth():  # the cluster refuses a driver without its token, and says why
        alone = _join_without_token(cluster, tmp_path / "home")
        assert alone.returncode != 0 and "token authentication" in alone.stderr, alone.stderr
    three = RoundSchedule(3, 1)  # rounds after the first: the window for the kill
    ref = tiny(tmp_path / "local", augmented=three, baselines=three, workers=2)
    run_sweep(ref, progress=False)
    cfg = dataclasses.replace(ref, out=tmp_path / "ray", backend="ray",
                              ray_address=cluster.address, workers=None)
    (tmp_path / "cfg.pkl").write_bytes(pickle.dumps(cfg))
    with open(tmp_path / "driver.log", "w") as log:
        driver = subprocess.Popen([sys.executable, "-c", DRIVER, str(tmp_path / "cfg.pkl"),
                                   str(tmp_path / "summary.pkl")], env=_env(cluster.token),
                                  stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        victim, killed, kept = None, None, {}
        deadline = time.monotonic() + SWEEP_TIMEOUT_S
        while driver.poll() is None and time.monotonic() < deadline and killed is None:
            if victim is None:
                lines = cluster.job_lines("worker")
                victim = (lines[0][0], lines[0][1], lines[0][3]) if lines else None
            if victim is not None:
                job_dir = cfg.job_dir(victim[0], victim[1])
                if (round_dir(job_dir, 0) / ROUND_FILE).exists():
                    kept = _files(round_dir(job_dir, 0))
                    killed = not (job_dir / JOB_FILE).exists()  # else it finished: too late
                    cluster.kill("worker")
            time.sleep(0.02)
        rc = driver.wait(timeout=max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        rc = None
    finally:
        _kill_session(driver.pid)
    why = f"driver log:\n{(tmp_path / 'driver.log').read_text()[-4000:]}"
    assert victim is not None, f"no job ran on the worker node; {why}"
    assert killed, f"{victim[:2]} finished before the worker node could be killed; {why}"
    assert rc == 0, f"the sweep gave {rc}; {why}"
    summary = pickle.loads((tmp_path / "summary.pkl").read_bytes())
    assert not summary.failed and len(summary.finished) == 2, why
    # rerun on the head by a process other than the killed one, resuming after round 0
    method, seed, killed_pid = victim
    job = read_job(cfg.job_dir(method, seed) / JOB_FILE)
    assert job is not None and job.finished and job.pid != killed_pid
    on_head = [(r, line) for m, s, r, _, line in cluster.job_lines("head")
               if (m, s) == (method, seed)]
    assert [r for r, _ in on_head if r == 0], on_head
    assert all("done earlier" in line for r, line in on_head if r == 0), on_head
    assert any("done earlier" not in line for r, line in on_head if r > 0), on_head
    assert _files(round_dir(cfg.job_dir(method, seed), 0)) == kept  # not redone, not rewritten
    assert jobs_of(cfg.out, cfg) == jobs_of(ref.out, ref)
    assert report_tables(cfg.out) == report_tables(ref.out)

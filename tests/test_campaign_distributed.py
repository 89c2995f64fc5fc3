"""A real distributed fault: a campaign on a `dask scheduler` + two `dask worker` processes,
one of which is killed with SIGKILL mid-run.

Everything runs on 127.0.0.1 as separate process groups (not a LocalCluster), every wait is
bounded, and every process group is killed in a ``finally``. The scheduler and the workers
also carry their own exit timers (``--idle-timeout``, ``--death-timeout``) in case this test
process itself is killed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from lpvctrl import campaign as camp

DASK = Path(sys.executable).with_name("dask")
SRC = Path(__file__).resolve().parent.parent / "src"

pytestmark = pytest.mark.skipif(not DASK.exists(), reason=f"the dask CLI ({DASK}) is missing")

# l2-unstable, 400 steps a run: ~0.15-0.4 s each, 30 chunks. The command line writes its
# first chunks in a burst (its first Parquet write is slow; the refused-scheduler check below
# takes up to 2 s meanwhile), up to 13 at once: 15 chunks let that burst reach the mid-run
# check below
N_RUNS, CHUNK = 60, 2
N_CHUNKS = N_RUNS // CHUNK


def _env() -> dict:
    extra = [p for p in [os.environ.get("PYTHONPATH")] if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), *extra]), "COLUMNS": "200"}


def _spawn(args, log: Path) -> subprocess.Popen:
    # own session = own process group, so a worker is killed with its nanny and the worker
    # process the nanny forked, as a lost machine would be
    with open(log, "wb") as fh:
        return subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=_env(),
                                start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        pass


def _wait(cond, limit: float, what: str):
    end = time.monotonic() + limit
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(0.1)
    pytest.fail(f"{what} within {limit:g} s")


def _address(sched_file: Path):
    try:
        return json.loads(sched_file.read_text())["address"]
    except (OSError, ValueError, KeyError):
        return None


def _io_loops() -> int:
    """The IO-loop threads of distributed's clients alive in this process."""
    return sum(t.name == "IO loop" for t in threading.enumerate())


def test_worker_killed_mid_run_every_run_exactly_once(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    out = tmp_path / "out"
    procs: list[subprocess.Popen] = []
    t0 = time.monotonic()
    try:
        procs.append(_spawn([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--scheduler-file", str(sched_file), "--no-dashboard",
                             "--idle-timeout", "180s"], tmp_path / "scheduler.log"))
        address = _wait(lambda: _address(sched_file), 30, "the scheduler did not start")
        workers = [_spawn([str(DASK), "worker", "--scheduler-file", str(sched_file),
                           "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                           "--no-dashboard", "--death-timeout", "30s",
                           "--local-directory", str(tmp_path / f"w{k}")],
                          tmp_path / f"worker{k}.log") for k in range(2)]
        procs += workers
        from distributed import Client

        cmd = [sys.executable, "-m", "lpvctrl.cli", "campaign", "l2-unstable",
               "--runs", str(N_RUNS), "--chunk-size", str(CHUNK), "--seed", "5",
               "--scheduler", address, "--out", str(out)]
        cli_log = tmp_path / "cli.log"
        with Client(address, timeout=10, set_as_default=False) as c:
            c.wait_for_workers(2, timeout=40)
            t_ready = time.monotonic() - t0
            cli = _spawn(cmd, cli_log)
            procs.append(cli)
            # while the command line starts (seconds of imports): warm the workers up (imports
            # and the H∞ design each run shares), only to keep this test short
            c.run(camp._l2_task, {"system": "unstable", "steps": 1, "seed": 0})
            worker_addr = next(iter(c.nthreads()))
        # a Dask server that is not a scheduler, a worker's own port, greets like one but is
        # refused within the connect timeout
        loops_before = _io_loops()
        with pytest.raises(camp.CampaignError, match="cannot reach the Dask scheduler"):
            camp.run_campaign(camp.make_campaign("l2-unstable", 2, steps=5), tmp_path / "x",
                              scheduler=worker_addr, timeout=2)
        # ... and leaves nothing behind: the refused client's IO loop is closed, so the next
        # client of this process starts (a half-built client left to the garbage collector
        # made the next one fail after 10 s, or hang, when collected in its IO-loop thread)
        assert _io_loops() == loops_before
        with Client(address, timeout=10, set_as_default=False) as c:
            assert len(c.nthreads()) == 2
        parts = out / "parts"

        def some_chunks_written():
            n = len(list(parts.glob("chunk-*.parquet"))) if parts.is_dir() else 0
            return n if n >= 2 or cli.poll() is not None else 0

        written_at_kill = _wait(some_chunks_written, 60, "no chunk was written")
        assert cli.poll() is None, cli_log.read_text()
        # SIGKILL while chunks are still queued: both workers (one thread each) are busy, so
        # the victim dies with a chunk in flight, which the scheduler must run again
        _kill(workers[0])
        t_kill = time.monotonic() - t0
        assert written_at_kill <= N_CHUNKS - 3
        try:
            rc = cli.wait(90)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the campaign did not finish after the kill:\n{cli_log.read_text()}")
        resumed = rc != 0
        if resumed:  # the promise allows one resume after a lost worker
            resume = _spawn(cmd, tmp_path / "cli-resume.log")
            procs.append(resume)
            rc = resume.wait(90)
        assert rc == 0, cli_log.read_text()
        print(f"cluster ready {t_ready:.1f} s, worker killed at {t_kill:.1f} s with "
              f"{written_at_kill}/{N_CHUNKS} chunks written, campaign done at "
              f"{time.monotonic() - t0:.1f} s ({'one resume' if resumed else 'no resume'})")

        res = camp.load_results(out)
        ids = res["run_id"].tolist()
        assert len(ids) == N_RUNS                      # rows written == runs requested
        assert sorted(ids) == list(range(N_RUNS))      # every run id exactly once
        assert len(list(parts.glob("chunk-*.parquet"))) == N_CHUNKS
        assert not list(parts.glob("*.tmp"))
        # the results are those of the campaign's own seeds, whichever worker ran them
        spec = camp.make_campaign("l2-unstable", N_RUNS, seed=5)
        assert res["param_seed"].tolist() == [r["seed"] for r in spec.runs]
        assert res["bound_violations"].sum() == 0
        assert json.loads((out / "summary.json").read_text())["runs"] == N_RUNS
        # the fault did reach the scheduler while the campaign ran
        assert "Remove worker" in (tmp_path / "scheduler.log").read_text()
    finally:
        for p in reversed(procs):
            _kill(p)

import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from lpvctrl import campaign as camp
from lpvctrl.cli import app


def test_sync_campaign_and_resume_exactly_once(tmp_path):
    spec = camp.make_campaign("l2-unstable", 30, seed=7, steps=100)
    # first attempt "killed" after 2 of 5 chunks
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=6, max_chunks=2)
    part = camp.load_results(tmp_path)
    assert len(part["run_id"]) == 12
    # a stale temporary file from the kill must not count
    (tmp_path / "parts" / "chunk-000002.parquet.tmp").write_bytes(b"garbage")
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=6)
    res = camp.load_results(tmp_path)
    assert sorted(res["run_id"].tolist()) == list(range(30))  # every run exactly once
    # the ℓ2 bound holds on every random sequence (time-domain check of the certificate)
    assert res["bound_violations"].sum() == 0
    assert np.all(res["l2_ratio"] <= res["gamma_bound"])
    # resuming with another specification is refused
    other = camp.make_campaign("l2-unstable", 31, seed=7, steps=100)
    with pytest.raises(camp.CampaignError, match="different specification"):
        camp.run_campaign(other, tmp_path, workers=0)


def test_dask_one_and_two_workers_identical(tmp_path):
    spec = camp.make_campaign("l2-unstable", 12, seed=3, steps=60)
    camp.run_campaign(spec, tmp_path / "w1", workers=1, chunk_size=3)
    camp.run_campaign(spec, tmp_path / "w2", workers=2, chunk_size=3)
    a, b = camp.load_results(tmp_path / "w1"), camp.load_results(tmp_path / "w2")
    np.testing.assert_array_equal(a["run_id"], b["run_id"])
    np.testing.assert_array_equal(a["l2_ratio"], b["l2_ratio"])


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    spec = camp.make_campaign("l2-unstable", 2, seed=0, steps=10)
    with pytest.raises(camp.CampaignError, match="cannot reach the Dask scheduler"):
        camp.run_campaign(spec, tmp_path, scheduler="tcp://127.0.0.1:9", timeout=2)


def test_cli_campaign_and_unknown_name(tmp_path):
    r = CliRunner().invoke(app, ["campaign", "l2-pressurizer", "--runs", "6", "--workers", "0",
                                 "--out", str(tmp_path), "--chunk-size", "3"])
    assert r.exit_code == 0, r.stdout
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["runs"] == 6 and s["bound_violations"]["max"] == 0
    assert (tmp_path / "summary.png").stat().st_size > 5000
    r = CliRunner().invoke(app, ["campaign", "nope", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "unknown campaign" in " ".join(r.stderr.split())


def test_bad_campaign_settings(tmp_path):
    spec = camp.make_campaign("l2-unstable", 4, seed=0, steps=10)
    with pytest.raises(camp.CampaignError, match="chunk_size"):
        camp.run_campaign(spec, tmp_path, workers=0, chunk_size=0)
    assert not (tmp_path / "campaign.json").exists()  # nothing persisted by a refused start
    with pytest.raises(camp.CampaignSettingsError, match="only tcp://HOST:PORT"):
        camp.run_campaign(spec, tmp_path / "b", scheduler="http://nowhere", timeout=1)
    bad = camp.CampaignSpec("bad", _bad_task, [{"seed": 1}])
    with pytest.raises(camp.CampaignError, match="reserved"):
        camp.run_campaign(bad, tmp_path / "c", workers=0)


def _bad_task(params):
    return {"run_id": 99}


def test_resume_with_other_chunk_size_keeps_stored_chunking(tmp_path):
    spec = camp.make_campaign("l2-unstable", 10, seed=1, steps=20)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=3, max_chunks=2)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=5)
    assert sorted(camp.load_results(tmp_path)["run_id"].tolist()) == list(range(10))


def test_chapter4_campaign_shares_one_saved_design(tmp_path):
    spec = camp.make_campaign("unstable-lpv", 6, seed=2, out_dir=tmp_path, steps=20)
    assert (tmp_path / "design" / "unstable-lpv.json").exists()
    assert {r["mode"] for r in spec.runs} == {"type1", "type2", "type3"}
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=3)
    res = camp.load_results(tmp_path)
    assert len(res["run_id"]) == 6
    assert res["violations"].sum() == 0 and res["dissipation_failures"].sum() == 0


def test_lambda_sweep_campaign(tmp_path):
    spec = camp.make_campaign("unstable-lpv-lambda", 3, seed=0, out_dir=tmp_path)
    assert [r["lam"] for r in spec.runs] == [1.0, 15.5, 30.0]
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=3)
    res = camp.load_results(tmp_path)
    # Lemma 4.5: a larger λ relaxes (4.17b), so S can only grow
    assert np.all(np.diff(res["area_S"]) >= -1e-9)
    assert np.all(res["gamma_hat"] < 1.0)


def test_npp_M_sweep_campaign(tmp_path):
    """Fig. 3.6 as a campaign (short horizon here): one run per M, constraints held."""
    assert "npp-M" in camp.available_campaigns()
    spec = camp.make_campaign("npp-M", 2, seed=0, out_dir=tmp_path, steps=30)
    assert [r["M"] for r in spec.runs] == [5, 10]
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=1)
    res = camp.load_results(tmp_path)
    assert sorted(res["param_M"].tolist()) == [5, 10]
    assert res["violations"].sum() == 0
    assert np.all(res["max_abs_u2"] <= 1.6823 + 1e-6)
    # updates at k = 0, M, 2M, … within 30 samples
    assert sorted(res["gain_updates"].tolist()) == [3, 6]


def test_unknown_sweep_names_the_available_ones():
    with pytest.raises(KeyError, match="npp-M"):
        camp.make_campaign("npp-Q", 2)


# -- "Trust at the edges" 7: arguments, resume, damaged folders -----------------------------------
@pytest.mark.parametrize("kw, match", [
    ({"n_runs": -5}, r"n_runs must be in \[1, 1000000\], got -5"),
    ({"n_runs": 0}, "n_runs must be in"),
    ({"n_runs": True}, "n_runs must be an integer"),
    ({"n_runs": 2.5}, "n_runs must be an integer"),
    ({"n_runs": 10**7}, "n_runs must be in"),
    ({"seed": -1}, "seed must be ≥ 0, got -1"),
    ({"seed": "0"}, "seed must be an integer"),
    ({"chunk_size": 0}, "chunk_size must be ≥ 1"),
    ({"workers": -1}, "workers must be ≥ 0"),
    ({"workers": 10**6}, "workers = 1000000 exceeds"),
    ({"scheduler": ""}, "scheduler must be an address"),
    ({"scheduler": "tcp://127.0.0.1"}, "not of the form tcp://HOST:PORT"),
    ({"scheduler": "tcp://127.0.0.1:0"}, "not of the form"),
    ({"scheduler": "tcp://127.0.0.1:65536"}, "not of the form"),
    ({"scheduler": "tcp://127.0.0.1:8786/x"}, "not of the form"),
    ({"scheduler": "tls://127.0.0.1:8786"}, "only tcp://HOST:PORT"),
    ({"timeout": 0}, "timeout must be a finite number"),
    ({"timeout": float("nan")}, "timeout must be a finite number"),
    ({"timeout": float("inf")}, "timeout must be a finite number"),
])
def test_settings_name_the_argument(kw, match):
    with pytest.raises(camp.CampaignSettingsError, match=match) as info:
        camp.check_settings(**kw)
    assert isinstance(info.value, ValueError)  # a domain error, caught as ValueError too


def test_make_campaign_refuses_bad_runs_and_seed(tmp_path):
    # was: OverflowError from SeedSequence.spawn(-5)
    with pytest.raises(camp.CampaignSettingsError, match="n_runs must be in"):
        camp.make_campaign("l2-unstable", -5)
    with pytest.raises(camp.CampaignSettingsError, match="seed must be ≥ 0"):
        camp.make_campaign("l2-unstable", 3, seed=-2)
    with pytest.raises(camp.CampaignSettingsError, match="steps must be ≥ 1"):
        camp.make_campaign("l2-unstable", 3, steps=0)   # was silently replaced by 400
    # checked before a case module computes and saves its design
    with pytest.raises(camp.CampaignSettingsError, match="n_runs"):
        camp.make_campaign("unstable-lpv", 0, out_dir=tmp_path)
    assert not (tmp_path / "design").exists()
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(camp.CampaignSettingsError, match="is a file"):
        camp.run_campaign(camp.make_campaign("l2-unstable", 2, steps=5), f, workers=0)
    with pytest.raises(camp.UnknownCampaignError, match="available: l2-pressurizer") as info:
        camp.make_campaign("nope", 2)
    assert isinstance(info.value, KeyError) and str(info.value).startswith("unknown campaign")


@given(st.text(max_size=40))
@settings(max_examples=300, deadline=None)
def test_scheduler_address_parser_is_total(text):
    """Any text is either a tcp address with a valid port or a named CampaignSettingsError."""
    try:
        address, host, port = camp.parse_scheduler_address(text)
    except camp.CampaignSettingsError as exc:
        assert "scheduler" in str(exc)
        return
    assert address.startswith("tcp://") and host and 1 <= port <= 65535


@given(st.integers(1, 65535), st.sampled_from(["127.0.0.1", "localhost", "[::1]", "node-3.x"]))
def test_scheduler_address_round_trip(port, host):
    address, h, p = camp.parse_scheduler_address(f"{host}:{port}")
    assert (address, h, p) == (f"tcp://{host}:{port}", host.strip("[]"), port)


@pytest.mark.parametrize("args, option", [
    (["--runs", "-5"], "--runs"),
    (["--seed", "-1"], "--seed"),
    (["--chunk-size", "0"], "--chunk-size"),
    (["--workers", "-1"], "--workers"),
    (["--scheduler", "http://127.0.0.1:1"], "--scheduler"),
    (["--scheduler", "127.0.0.1"], "--scheduler"),
    (["--connect-timeout", "0"], "--connect-timeout"),
    (["--connect-timeout", "nan"], "--connect-timeout"),
])
def test_cli_bad_arguments_rc2_naming_the_option(tmp_path, args, option):
    r = CliRunner().invoke(app, ["campaign", "l2-unstable", "--workers", "0",
                                 "--out", str(tmp_path / "o"), *args])
    text = " ".join(r.stderr.split())
    assert r.exit_code == 2 and isinstance(r.exception, SystemExit), text
    assert f"error: {option}" in text and "Traceback" not in text
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_cli_out_is_a_file(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    r = CliRunner().invoke(app, ["campaign", "l2-unstable", "--workers", "0", "--out", str(f)])
    text = " ".join(r.stderr.split())
    assert r.exit_code == 2 and "error: --out" in text and "is a file, not a folder" in text


def _chunk(tmp_path, i):
    return tmp_path / "parts" / f"chunk-{i:06d}.parquet"


def test_truncated_chunk_is_recomputed_on_resume(tmp_path):
    spec = camp.make_campaign("l2-unstable", 12, seed=4, steps=20)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=4, max_chunks=2)
    good = camp.load_results(tmp_path)
    raw = _chunk(tmp_path, 1).read_bytes()
    _chunk(tmp_path, 1).write_bytes(raw[: len(raw) // 2])  # a kill mid-write, without rename
    # was: ArrowInvalid out of load_results
    with pytest.raises(camp.CampaignError, match=r"chunk-000001\.parquet is unreadable"):
        camp.load_results(tmp_path)
    with pytest.warns(RuntimeWarning, match=r"chunk-000001\.parquet is unreadable"):
        camp.run_campaign(spec, tmp_path, workers=0, chunk_size=4)
    res = camp.load_results(tmp_path)
    assert res["run_id"].tolist() == list(range(12))
    np.testing.assert_array_equal(res["l2_ratio"][:8], good["l2_ratio"])  # same seeds


def test_chunk_with_foreign_run_ids_is_recomputed(tmp_path):
    spec = camp.make_campaign("l2-unstable", 9, seed=4, steps=20)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=3)
    _chunk(tmp_path, 2).write_bytes(_chunk(tmp_path, 0).read_bytes())  # runs 0..2 twice
    with pytest.raises(camp.CampaignError, match=r"chunk-000002\.parquet holds 3 rows, ids 0..2"):
        camp.load_results(tmp_path)
    with pytest.warns(RuntimeWarning, match="instead of the 3 runs 6..8"):
        camp.run_campaign(spec, tmp_path, workers=0)
    assert camp.load_results(tmp_path)["run_id"].tolist() == list(range(9))
    # a file no chunk of the campaign is named is refused, not silently loaded
    _chunk(tmp_path, 7).write_bytes(_chunk(tmp_path, 0).read_bytes())
    with pytest.raises(camp.CampaignError, match=r"chunk-000007\.parquet is not a chunk"):
        camp.load_results(tmp_path)
    with pytest.raises(camp.CampaignError, match=r"chunk-000007\.parquet which no chunk"):
        camp.run_campaign(spec, tmp_path, workers=0)


@pytest.mark.parametrize("text, match", [
    ("[1, 2]", "holds a JSON list"),
    ("{not json", "is corrupt"),
    ('{"name": "l2-unstable", "n_runs": 4, "chunk_size": 0, "fingerprint": "x"}',
     r"chunk_size is not an integer ≥ 1 \(got 0\)"),
    ('{"name": 3, "n_runs": "4", "chunk_size": 2}', "name is not a string"),
])
def test_malformed_campaign_json_names_the_file(tmp_path, text, match):
    spec = camp.make_campaign("l2-unstable", 4, seed=0, steps=5)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=2, max_chunks=1)
    (tmp_path / "campaign.json").write_text(text)
    # was: AttributeError ('list' object has no attribute 'get')
    with pytest.raises(camp.CampaignError, match=f"campaign file .*campaign.json.*{match}"):
        camp.run_campaign(spec, tmp_path, workers=0)
    with pytest.raises(camp.CampaignError, match="campaign.json"):
        camp.load_results(tmp_path)


def test_chunks_without_campaign_json_are_not_adopted(tmp_path):
    spec = camp.make_campaign("l2-unstable", 4, seed=0, steps=5)
    camp.run_campaign(spec, tmp_path, workers=0, chunk_size=2, max_chunks=1)
    (tmp_path / "campaign.json").unlink()
    with pytest.raises(camp.CampaignError, match="campaign.json is missing"):
        camp.run_campaign(spec, tmp_path, workers=0)


def test_load_results_of_missing_or_file_folder(tmp_path):
    with pytest.raises(camp.CampaignError, match="does not exist"):
        camp.load_results(tmp_path / "nope")
    (tmp_path / "f").write_text("")
    with pytest.raises(camp.CampaignError, match="a file"):
        camp.load_results(tmp_path / "f")
    assert camp.load_results(tmp_path) == {}  # an empty folder: no runs yet


def test_failing_run_names_its_run_id(tmp_path):
    bad = camp.CampaignSpec("boom", _raising_task, [{"seed": 1}, {"seed": 2}])
    with pytest.raises(camp.CampaignError, match="run 1 failed: ZeroDivisionError"):
        camp.run_campaign(bad, tmp_path, workers=0)
    assert camp.load_results(tmp_path) == {}  # the chunk with the failed run is not written


def _raising_task(params):
    if params["seed"] == 2:
        raise ZeroDivisionError("x")
    return {"y": 1.0}


def _threads_task(params):
    import numba

    return {"threads": float(numba.get_num_threads())}


def test_runs_use_one_numba_thread_and_the_caller_keeps_its_own(tmp_path):
    """The campaign parallelizes across runs: each run sees one numba thread (the IPM's
    ranges of blocks in turn), and the caller's setting is restored after the chunk."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one core: nothing to restore")
    before = numba.get_num_threads()
    numba.set_num_threads(2)
    try:
        spec = camp.CampaignSpec("threads", _threads_task, [{"seed": 1}, {"seed": 2}])
        camp.run_campaign(spec, tmp_path, workers=0)
        assert numba.get_num_threads() == 2
    finally:
        numba.set_num_threads(before)
    assert camp.load_results(tmp_path)["threads"].tolist() == [1.0, 1.0]


# -- "Trust at the edges" 6: a scheduler address that is not a Dask scheduler ---------------------
SRC = Path(__file__).resolve().parent.parent / "src"


def _dask_greeting() -> bytes:
    """What a Dask server sends first: its handshake, framed as the TCP comm frames it."""
    m = msgpack.packb({"compression": None, "python": (3, 11, 7), "pickle-protocol": 5})
    body = struct.pack("=QQ", 1, len(m)) + m
    return struct.pack("=Q", len(body)) + body


class _FakeServer:
    """A loopback TCP server that sends ``reply`` to every connection (bounded lifetime)."""

    def __init__(self, reply: bytes, close: bool = False, life: float = 60.0):
        self.reply, self.close, self.life = reply, close, life
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)

    def _serve(self):
        conns = []
        end = time.monotonic() + self.life
        while not self.stop.is_set() and time.monotonic() < end:
            try:
                c, _ = self.sock.accept()
            except OSError:  # accept timeout: look at the stop flag again
                continue
            conns.append(c)
            try:
                c.sendall(self.reply)
            except OSError:
                pass
            if self.close:
                c.close()
        for c in conns:
            c.close()
        self.sock.close()

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(5)


HTTP_REPLY = b"HTTP/1.0 400 Bad Request\r\nContent-Type: text/html\r\n\r\n<html></html>"


@pytest.mark.parametrize("reply, close, why", [
    (HTTP_REPLY, True, "not the length of a Dask handshake"),  # was: 3.07 EiB MemoryError
    (b"\xff" * 64, False, "not the length of a Dask handshake"),
    (b"\x2a" + b"\0" * 7, False, "no Dask handshake before the timeout"),  # then silence
    (b"", True, "closed before a complete Dask handshake"),
    (_dask_greeting(), False, "could not register"),  # greets, then never answers
    (_dask_greeting() + HTTP_REPLY, False, "could not register"),
], ids=["http", "garbage", "length-then-silence", "close", "greet-then-silence",
        "greet-then-http"])
def test_non_dask_service_is_a_campaign_error_within_the_timeout(tmp_path, reply, close, why):
    spec = camp.make_campaign("l2-unstable", 2, steps=5)
    with _FakeServer(reply, close) as srv:
        t0 = time.monotonic()
        with pytest.raises(camp.CampaignError, match=f"cannot reach the Dask scheduler.*{why}"):
            camp.run_campaign(spec, tmp_path, scheduler=f"tcp://127.0.0.1:{srv.port}",
                              timeout=2)
        assert time.monotonic() - t0 < 2 + 1.0
    assert not list((tmp_path / "parts").glob("chunk-*"))


def test_connect_watchdog_bounds_a_stuck_connection(tmp_path, monkeypatch):
    """Whatever blocks inside the connection (a DNS look-up, say), the watchdog answers."""
    release = threading.Event()
    monkeypatch.setattr(camp, "_dask_handshake", lambda *a: release.wait(30))
    spec = camp.make_campaign("l2-unstable", 2, steps=5)
    t0 = time.monotonic()
    try:
        with pytest.raises(camp.CampaignError, match="did not complete in time"):
            camp.run_campaign(spec, tmp_path, scheduler="tcp://127.0.0.1:9", timeout=1)
        assert time.monotonic() - t0 < 1 + 1.0
    finally:
        release.set()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(args, timeout=120):
    """``lpvctrl campaign ARGS`` as a subprocess with a hard time limit (it can never hang)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])]), "COLUMNS": "200"}
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "lpvctrl.cli", "campaign", *args], env=env,
                       capture_output=True, text=True, timeout=timeout)
    return r, time.monotonic() - t0


def test_cli_against_http_server_rc2_within_timeout(tmp_path):
    port = _free_port()
    srv = subprocess.Popen([sys.executable, "-m", "http.server", str(port), "--bind",
                            "127.0.0.1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           start_new_session=True)
    try:
        for _ in range(100):  # bounded wait for it to listen
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        else:
            pytest.fail("http.server did not start")
        # was: no exit after 300 s (the client waited forever for a Dask handshake)
        r, dt = _cli(["l2-unstable", "--runs", "4", "--out", str(tmp_path),
                      "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "3"])
        text = " ".join(r.stderr.split())  # errors go to stderr, one line
        assert r.returncode == 2, (r.stdout, r.stderr)
        assert "cannot reach the Dask scheduler" in text and "no Dask handshake" in text
        assert "Traceback" not in r.stdout + r.stderr
        assert dt < 3 + 30  # the timeout plus interpreter start-up on a loaded machine
    finally:
        os.killpg(srv.pid, signal.SIGKILL)
        srv.wait(10)


def test_cli_against_http_bytes_rc2(tmp_path):
    with _FakeServer(HTTP_REPLY, close=True) as srv:
        r, dt = _cli(["l2-unstable", "--runs", "4", "--out", str(tmp_path),
                      "--scheduler", f"127.0.0.1:{srv.port}", "--connect-timeout", "3"])
    text = " ".join(r.stderr.split())  # errors go to stderr, one line
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "not the length of a Dask handshake" in text
    assert "MemoryError" not in r.stdout + r.stderr and "Traceback" not in r.stderr
    assert dt < 3 + 30

"""Monte Carlo and sweep campaigns on Dask, resumable, results in a Parquet dataset.

A campaign is a list of runs (one dict of parameters each, including its own ``seed``) and a
task ``task(params) -> dict of scalars``. Runs are grouped in chunks; each chunk is executed
on a Dask worker (a :class:`distributed.LocalCluster` by default, or the cluster behind a
scheduler address) and written by the client as ``OUT/parts/chunk-NNNNNN.parquet`` with an
atomic rename. Only the client writes, once per finished chunk, so a chunk file exists only
once all of its runs finished, and a chunk recomputed after a lost worker is still written
once. A campaign killed mid-way and restarted verifies every chunk file already present
(readable, holding exactly the run ids of its chunk), recomputes the missing or damaged ones,
and ends with every run present exactly once. ``OUT/campaign.json`` records the
specification; resuming with another one is refused.

Connecting to a scheduler address is bounded by one timeout (10 s by default): the address
must speak the Dask comm protocol (its handshake is read and checked before a
:class:`distributed.Client` is made), and the whole connection runs under a watchdog, so a
service that is not a Dask scheduler gives a :class:`CampaignError` within the timeout
instead of a hang or an allocation of gibibytes.

Every run's seed derives from the campaign seed and the run index only, so the results do not
depend on the number of workers.

This module is the runner (scheduling, chunks, resume, the campaign registry); what a campaign
is — :class:`CampaignSpec`, :func:`run_seeds`, :func:`sweep`, the campaign errors — is defined
in :mod:`lpvctrl.campaign_spec`, which the case studies import (no Dask there), and
re-exported here.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import re
import socket
import struct
import threading
import time
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .campaign_spec import (
    MAX_RUNS,
    CampaignError,
    CampaignSettingsError,
    CampaignSpec,
    UnknownCampaignError,
    _check_int,
    _label,
    run_seeds,
    sweep,
)

__all__ = ["CONNECT_TIMEOUT_S", "MAX_RUNS", "STALL_TIMEOUT_S", "BUILTIN_CAMPAIGNS",
           "CampaignError", "CampaignSettingsError", "CampaignSpec", "UnknownCampaignError",
           "available_campaigns", "builtin_campaign", "check_settings", "load_results",
           "make_campaign", "max_local_workers", "parse_scheduler_address", "plot_results",
           "run_campaign", "run_seeds", "summarize", "sweep"]

#: Default bound, in seconds, on connecting to a scheduler address (``--connect-timeout``).
CONNECT_TIMEOUT_S = 10.0
#: Default bound, in seconds, on a cluster that has no live worker while chunks are pending.
STALL_TIMEOUT_S = 60.0
#: A Dask handshake is a small msgpack map (~60 bytes); anything larger is not one.
_MAX_HANDSHAKE_BYTES = 1 << 16
#: Interval of the cluster-health check while chunks are pending.
_POLL_S = 1.0


# -- argument checks ---------------------------------------------------------------------------
def max_local_workers() -> int:
    """Most local worker processes a campaign starts (4 per CPU, at least 8)."""
    return max(8, 4 * (os.cpu_count() or 1))


def parse_scheduler_address(address, cli: bool = False) -> tuple[str, str, int]:
    """``(normalised address, host, port)`` of a scheduler address ``[tcp://]HOST:PORT``.

    Only plain TCP is supported (``tls://`` needs a security configuration the campaign does
    not take); an IPv6 host is written in brackets, ``tcp://[::1]:8786``.
    """
    name = _label("scheduler", cli)
    if not isinstance(address, str) or not address.strip():
        raise CampaignSettingsError(
            f"{name} must be an address tcp://HOST:PORT, got {address!r}")
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme.lower() != "tcp":
        raise CampaignSettingsError(
            f"{name} {address!r}: only tcp://HOST:PORT addresses are supported "
            f"(got scheme {scheme!r})")
    m = re.fullmatch(r"(\[[0-9A-Fa-f:.]+\]|[^\s/:\[\]@?#]+):(\d{1,5})", rest)
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise CampaignSettingsError(
            f"{name} {address!r} is not of the form tcp://HOST:PORT (PORT in 1..65535)")
    host, port = m.group(1).strip("[]"), int(m.group(2))
    return f"tcp://{rest}", host, port


def check_settings(*, n_runs=None, workers=1, chunk_size=20, seed=0, scheduler=None,
                   timeout=CONNECT_TIMEOUT_S, out_dir=None, cli: bool = False) -> None:
    """Refuse out-of-domain campaign arguments before anything is computed or written.

    Raises :class:`CampaignSettingsError` naming the argument (with ``cli=True``, the
    command-line option: ``--runs``, ``--workers``, ``--chunk-size``, ``--seed``,
    ``--scheduler``, ``--connect-timeout``, ``--out``).
    """
    if n_runs is not None:
        _check_int("n_runs", n_runs, 1, MAX_RUNS, cli)
    _check_int("seed", seed, 0, None, cli)
    _check_int("chunk_size", chunk_size, 1, None, cli)
    workers = _check_int("workers", workers, 0, None, cli)
    if scheduler is None and workers > max_local_workers():
        raise CampaignSettingsError(
            f"{_label('workers', cli)} = {workers} exceeds {max_local_workers()} local worker "
            f"processes (4 per CPU); use a scheduler address to scale out")
    if scheduler is not None:
        parse_scheduler_address(scheduler, cli)
    if (isinstance(timeout, bool) or not isinstance(timeout, numbers.Real)
            or not math.isfinite(timeout) or timeout <= 0):
        raise CampaignSettingsError(
            f"{_label('timeout', cli)} must be a finite number of seconds > 0, got {timeout!r}")
    if out_dir is not None:
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise CampaignSettingsError(
                f"{_label('out_dir', cli)} {str(out)!r} is a file, not a folder")


# -- running chunks ----------------------------------------------------------------------------
def _chunk_name(i: int) -> str:
    return f"chunk-{i:06d}.parquet"


def _run_chunk(task: Callable[[dict], dict], chunk: list[tuple[int, dict]]) -> list[dict]:
    # the campaign's parallelism is its workers: each worker thread runs the IPM's ranges of
    # blocks in turn (one numba thread; the same arithmetic), not on threads of its own that
    # would contend with the other workers for the cores
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return [_run_one(task, run_id, params) for run_id, params in chunk]
    finally:
        numba.set_num_threads(before)


def _run_one(task: Callable[[dict], dict], run_id: int, params: dict) -> dict:
    t0 = time.perf_counter()
    try:
        out = task(params)
    except CampaignError:
        raise
    except Exception as exc:
        # the message carries the original type: a chained cause does not survive the
        # pickling that brings a worker's exception back to the client
        raise CampaignError(
            f"run {run_id} failed: {type(exc).__name__}: {exc}") from exc
    if not isinstance(out, dict):
        raise CampaignError(
            f"run {run_id}: the campaign task returned {type(out).__name__}, not a dict")
    clash = [k for k in out if k in ("run_id", "wall_s") or k.startswith("param_")]
    if clash:
        raise CampaignError(f"campaign task returned reserved column names {clash}")
    return {"run_id": run_id, **{f"param_{k}": v for k, v in params.items()}, **out,
            "wall_s": time.perf_counter() - t0}


def _write_chunk(path: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pa.Table.from_pylist(rows)
    except (pa.ArrowException, TypeError, ValueError) as exc:
        raise CampaignError(
            f"the results of {path.name} cannot be stored as Parquet (a task must return "
            f"scalars): {exc}") from None
    tmp = path.with_name(path.name + ".tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise CampaignError(f"cannot write {path}: {exc}") from None


def _read_chunk(path: Path, expected: list[int] | None):
    """``(table, None)`` for a sound chunk file, ``(None, what is wrong)`` otherwise."""
    import pyarrow.parquet as pq

    try:
        table = pq.ParquetFile(path).read()
    except Exception as exc:  # noqa: BLE001 - pyarrow raises OSError, ArrowInvalid, …
        return None, f"is unreadable ({type(exc).__name__}: {exc})"
    if "run_id" not in table.column_names:
        return None, "has no run_id column"
    try:
        ids = [int(v) for v in table.column("run_id").to_pylist()]
    except (TypeError, ValueError):
        return None, "has a run_id column that is not integer"
    if expected is not None and ids != expected:
        got = f"{len(ids)} rows" if not ids else f"{len(ids)} rows, ids {ids[0]}..{ids[-1]}"
        return None, (f"holds {got} instead of the {len(expected)} runs "
                      f"{expected[0]}..{expected[-1]}")
    return table, None


def _chunk_ids(i: int, chunk_size: int, n_runs: int) -> list[int]:
    return list(range(i * chunk_size, min((i + 1) * chunk_size, n_runs)))


def _chunk_index(name: str) -> int | None:
    m = re.fullmatch(r"chunk-(\d{6,})\.parquet", name)
    return int(m.group(1)) if m else None


def _read_meta(path: Path) -> dict:
    """The ``campaign.json`` of an output folder, checked field by field."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"campaign file {path} cannot be read: {exc}") from None
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CampaignError(
            f"campaign file {path} is corrupt ({exc}); use another output folder") from None
    if not isinstance(meta, dict):
        raise CampaignError(
            f"campaign file {path} holds a JSON {type(meta).__name__}, not an object with "
            "name, n_runs, chunk_size and fingerprint; use another output folder")
    problems = []
    if not isinstance(meta.get("name"), str):
        problems.append("name is not a string")
    if not isinstance(meta.get("fingerprint"), str):
        problems.append("fingerprint is not a string")
    for key, lo in (("n_runs", 0), ("chunk_size", 1)):
        v = meta.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            problems.append(f"{key} is not an integer ≥ {lo} (got {v!r})")
    if problems:
        raise CampaignError(
            f"campaign file {path} is malformed: {'; '.join(problems)}; "
            "use another output folder")
    return meta


def _describe_failure(fut) -> tuple[str, BaseException | None]:
    try:
        exc = fut.exception(timeout=5) if fut.status == "error" else None
    except Exception as err:  # noqa: BLE001 - a lost future raises on inspection too
        exc = err
    if exc is None:
        return f"the future is {fut.status} (the scheduler lost it)", None
    return f"{type(exc).__name__}: {exc}", exc


def _cluster_alive(client) -> bool:
    """Whether the client is connected and the cluster has at least one worker."""
    if getattr(client, "status", None) != "running":
        return False
    try:
        return len(client.nthreads(callback_timeout=5)) > 0
    except Exception:  # noqa: BLE001 - any failure to ask counts as not alive
        return False


def _run_on_cluster(client, spec, chunks, todo, parts, progress, done, total,
                    stall_timeout) -> int:
    import queue

    # finished futures arrive through their done-callbacks (public Future API, no default
    # client needed), so the wait for the next one can be bounded and the cluster checked
    arrived: queue.Queue = queue.Queue()
    futs = {}
    for i in todo:
        fut = client.submit(_run_chunk, spec.task, chunks[i], pure=False)
        futs[fut.key] = (i, fut)
        fut.add_done_callback(arrived.put)
    remaining = len(futs)
    stalled_since = None
    try:
        while remaining:
            try:
                fut = arrived.get(timeout=_POLL_S)
            except queue.Empty:
                if _cluster_alive(client):
                    stalled_since = None
                    continue
                # no chunk finished and no worker to run one: a cluster that lost all of its
                # workers (or a client that lost its scheduler) would otherwise wait forever
                now = time.monotonic()
                stalled_since = now if stalled_since is None else stalled_since
                if now - stalled_since > stall_timeout:
                    raise CampaignError(
                        f"the Dask cluster has had no worker (or the client no scheduler) for "
                        f"{stall_timeout:g} s with {remaining} chunks pending; the {done} "
                        "finished chunks are saved, run the campaign again to resume") from None
                continue
            stalled_since = None
            remaining -= 1
            i, _ = futs[fut.key]
            if fut.status != "finished":
                why, exc = _describe_failure(fut)
                ids = [run_id for run_id, _ in chunks[i]]
                raise CampaignError(
                    f"chunk {i} (runs {ids[0]}..{ids[-1]}) failed: {why}; the {done} "
                    "finished chunks are saved, run the campaign again to resume") from exc
            _write_chunk(parts / _chunk_name(i), fut.result())
            done += 1
            if progress:
                progress(done, total)
    finally:
        left = [f for _, f in futs.values() if not f.done()]
        if left:
            try:
                client.cancel(left)
            except Exception:  # noqa: BLE001 - a lost scheduler cannot cancel; nothing to undo
                pass
    return done


# -- connecting ----------------------------------------------------------------------------------
def _recv_exactly(sock: socket.socket, n: int, deadline: float, what: str) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f"no {what} before the timeout")
        sock.settimeout(left)
        try:
            data = sock.recv(n - len(buf))
        except TimeoutError:
            raise TimeoutError(f"no {what} before the timeout") from None
        if not data:
            raise ConnectionError(f"the connection was closed before a complete {what}")
        buf += data
    return bytes(buf)


def _dask_handshake(host: str, port: int, deadline: float) -> dict:
    """Open a TCP connection and check the greeting a Dask server sends first.

    On accepting a connection a Dask server writes its handshake (a msgpack map with
    ``compression``, ``python`` and ``pickle-protocol``) framed as: 8 bytes total length,
    8 bytes frame count, 8 bytes per frame length, the frames. It is decoded with plain
    msgpack (never a pickle) and every length is bounded before anything is allocated.
    """
    import msgpack

    last: Exception | None = None
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise ConnectionError(f"no TCP connection ({last})")
        try:
            sock = socket.create_connection((host, port), timeout=left)
            break
        except OSError as exc:  # refused / unreachable: the scheduler may be starting
            last = exc
            time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
    with sock:
        head = _recv_exactly(sock, 8, deadline, "Dask handshake")
        (total,) = struct.unpack("=Q", head)
        if not 16 <= total <= _MAX_HANDSHAKE_BYTES:
            raise ValueError(f"the first bytes {head!r} are not the length of a Dask handshake")
        body = _recv_exactly(sock, total, deadline, "Dask handshake")
    (n_frames,) = struct.unpack_from("=Q", body)
    if not 1 <= n_frames <= 16 or 8 * (1 + n_frames) > total:
        raise ValueError("the handshake frame count is implausible")
    lengths = struct.unpack_from(f"={n_frames}Q", body, 8)
    if 8 * (1 + n_frames) + sum(lengths) != total:
        raise ValueError("the handshake frame lengths do not add up")
    start = 8 * (1 + n_frames)
    try:
        msg = msgpack.unpackb(body[start:start + lengths[0]], raw=False, use_list=False,
                              strict_map_key=False)
    except Exception as exc:  # noqa: BLE001 - msgpack raises several unrelated types
        raise ValueError(f"the handshake is not msgpack ({exc})") from None
    if not (isinstance(msg, dict) and {"compression", "python"} <= set(msg)):
        raise ValueError(f"the handshake {msg!r:.80} lacks the Dask fields")
    return msg


def _failure(why: str, exc: BaseException) -> tuple[str, str, str]:
    """What the connection's error message needs of ``exc``: its text, not the exception
    (whose traceback would keep the frames of a half-built client alive)."""
    return why, type(exc).__name__, str(exc) or "timed out"


def _close_half_built_client(exc: BaseException) -> None:
    """Close the :class:`distributed.Client` whose constructor raised ``exc``, here and now.

    A ``Client`` that fails to register (a worker's port, a scheduler that goes away) has
    already started its IO-loop thread, and it sits in reference cycles, so only the cyclic
    garbage collector would close it, in whichever thread it happens to run. When that is the
    IO-loop thread of the next ``Client`` being started, the collected client's ``close()``
    waits for distributed's loop-runner lock, which that start holds while it waits for the
    thread: the next ``Client`` of the process failed after 10 s, or hung. So the half-built
    client is taken from the traceback's frames and closed in this thread, which holds no
    lock, and the frames are cleared so nothing keeps it alive.
    """
    from distributed import Client

    tb = exc.__traceback__
    while tb is not None:
        obj = tb.tb_frame.f_locals.get("self")
        if isinstance(obj, Client):
            try:
                obj.close(timeout=5)
            except Exception:  # noqa: BLE001, S110 - best effort: the connect error is reported
                pass
            break
        tb = tb.tb_next
    traceback.clear_frames(exc.__traceback__)


def _connect_address(address: str, host: str, port: int, deadline: float, box: dict) -> None:
    from distributed import Client

    try:
        _dask_handshake(host, port, deadline)
    except Exception as exc:  # noqa: BLE001 - every failure becomes one CampaignError
        box["error"] = _failure("it does not answer as a Dask scheduler", exc)
        return
    left = deadline - time.monotonic()
    try:
        client = Client(address, timeout=max(left, 0.1), set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - includes numpy's MemoryError on garbage bytes
        box["error"] = _failure("the Dask client could not register", exc)
        _close_half_built_client(exc)
        return
    if box.get("abandoned"):  # the watchdog gave up on us meanwhile: do not leak a client
        client.close()
        return
    box["client"] = client


def _connect(workers: int, scheduler: str | None, timeout: float):
    from distributed import Client, LocalCluster

    if scheduler:
        address, host, port = parse_scheduler_address(scheduler)
        deadline = time.monotonic() + timeout
        box: dict = {}
        # a watchdog thread: the handshake check bounds each read, but DNS look-ups and the
        # client's own registration have no bound of their own
        th = threading.Thread(target=_connect_address, args=(address, host, port, deadline, box),
                              name="lpvctrl-campaign-connect", daemon=True)
        th.start()
        th.join(timeout + 0.25)
        if th.is_alive():
            box["abandoned"] = True
            raise CampaignError(
                f"cannot reach the Dask scheduler at {scheduler!r} (connect timeout "
                f"{timeout:g} s): the connection did not complete in time; is it a Dask "
                "scheduler?")
        if "error" in box:
            why, kind, text = box["error"]
            raise CampaignError(
                f"cannot reach the Dask scheduler at {scheduler!r} (connect timeout "
                f"{timeout:g} s): {why} ({kind}: {text})") from None
        return box["client"], None
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        return Client(cluster), cluster
    except Exception as exc:  # noqa: BLE001 - spawning processes fails in many ways
        raise CampaignError(
            f"cannot start a local Dask cluster of {workers} workers: "
            f"{type(exc).__name__}: {exc}") from None


def _prepare(spec: CampaignSpec, out: Path, chunk_size: int):
    """Create or check the output folder; ``(meta, chunks, done, todo)`` of this start."""
    parts = out / "parts"
    if parts.exists() and not parts.is_dir():
        raise CampaignError(f"{parts} is a file; the campaign needs it as its parts folder")
    meta_p = out / "campaign.json"
    fp = spec.fingerprint()
    if meta_p.exists():
        meta = _read_meta(meta_p)
        if meta["fingerprint"] != fp or meta["n_runs"] != len(spec.runs):
            raise CampaignError(
                f"{out} holds campaign {meta['name']!r} with a different specification; "
                "use another output folder")
    else:
        if parts.is_dir() and any(parts.glob("chunk-*.parquet")):
            raise CampaignError(
                f"{parts} holds chunk files but {meta_p} is missing, so they cannot be matched "
                "to this campaign; use another output folder")
        meta = {"name": spec.name, "n_runs": len(spec.runs), "chunk_size": chunk_size,
                "fingerprint": fp}
        try:
            out.mkdir(parents=True, exist_ok=True)
            tmp = meta_p.with_name(meta_p.name + ".tmp")
            tmp.write_text(json.dumps(meta, indent=2))
            os.replace(tmp, meta_p)
        except OSError as exc:
            raise CampaignError(f"cannot write {meta_p}: {exc}") from None
    try:
        parts.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CampaignError(f"cannot create {parts}: {exc}") from None
    # on resume the stored chunking wins: chunk files are named by their index
    chunk_size = meta["chunk_size"]
    n = len(spec.runs)
    indexed = list(enumerate(spec.runs))
    chunks = [indexed[i:i + chunk_size] for i in range(0, n, chunk_size)]
    stray = [f.name for f in parts.glob("chunk-*.parquet")
             if (k := _chunk_index(f.name)) is None or k >= len(chunks)]
    if stray:
        raise CampaignError(
            f"{parts} holds {', '.join(sorted(stray)[:3])} which no chunk of this campaign "
            f"({len(chunks)} chunks) is named; remove it or use another output folder")
    todo = []
    for i in range(len(chunks)):
        path = parts / _chunk_name(i)
        if not path.exists():
            todo.append(i)
            continue
        _, problem = _read_chunk(path, _chunk_ids(i, chunk_size, n))
        if problem is not None:
            # a chunk written by a killed or foreign process: computed again and replaced
            # atomically, so the run is still stored exactly once
            warnings.warn(f"{path} {problem}; recomputing it", RuntimeWarning, stacklevel=3)
            todo.append(i)
    return parts, chunks, len(chunks) - len(todo), todo


def run_campaign(spec: CampaignSpec, out_dir, workers: int = 1, scheduler: str | None = None,
                 chunk_size: int = 20, progress: Callable[[int, int], None] | None = None,
                 timeout: float = CONNECT_TIMEOUT_S, max_chunks: int | None = None, client=None,
                 stall_timeout: float = STALL_TIMEOUT_S) -> Path:
    """Execute (or resume) a campaign; returns the folder of the Parquet dataset.

    Parameters
    ----------
    spec : CampaignSpec
    out_dir : path
        Output folder (created); must not be a file.
    workers : int
        Local Dask worker processes; ``0`` runs in this process (no Dask). At most
        :func:`max_local_workers`; ignored with ``scheduler``.
    scheduler : str, optional
        Address ``tcp://HOST:PORT`` of an existing Dask scheduler (scales out to its cluster).
    chunk_size : int
        Runs per chunk (the unit of atomic writing and of resumption). On resume the
        chunking stored in ``campaign.json`` wins.
    progress : callable, optional
        ``progress(finished_chunks, total_chunks)``.
    timeout : float
        Bound in seconds on connecting to ``scheduler`` (handshake check and client
        registration); a failure within it raises :class:`CampaignError`.
    max_chunks : int, optional
        Stop after this many new chunks (used to test resumption).
    client : distributed.Client, optional
        Use this client (and its cluster) instead of starting one; it is left open.
    stall_timeout : float
        Give up (:class:`CampaignError`) when no chunk finished and the cluster had no worker
        for this many seconds; the finished chunks stay and a rerun resumes.

    Raises
    ------
    CampaignSettingsError
        An argument is out of its domain (the message names it).
    CampaignError
        The scheduler is unreachable or is not a Dask scheduler, ``out_dir`` holds another
        or a malformed campaign, or a chunk failed (finished chunks are kept).
    """
    check_settings(workers=workers, chunk_size=chunk_size, scheduler=scheduler,
                   timeout=timeout, out_dir=out_dir)
    if max_chunks is not None:
        max_chunks = _check_int("max_chunks", max_chunks, 0)
    if (isinstance(stall_timeout, bool) or not isinstance(stall_timeout, numbers.Real)
            or not stall_timeout > 0):
        raise CampaignSettingsError(f"stall_timeout must be a number > 0, got {stall_timeout!r}")
    if not isinstance(spec, CampaignSpec) or not callable(spec.task):
        raise CampaignSettingsError(f"spec must be a CampaignSpec with a callable task, got "
                                    f"{type(spec).__name__}")
    out = Path(out_dir)
    parts, chunks, done, todo = _prepare(spec, out, chunk_size)
    if max_chunks is not None:
        todo = todo[:max_chunks]
    if progress:
        progress(done, len(chunks))
    if not todo:
        return parts
    if workers == 0 and not scheduler and client is None:
        for i in todo:
            _write_chunk(parts / _chunk_name(i), _run_chunk(spec.task, chunks[i]))
            done += 1
            if progress:
                progress(done, len(chunks))
        return parts
    own = client is None
    cluster = None
    if own:
        client, cluster = _connect(workers, scheduler, timeout)
    try:
        _run_on_cluster(client, spec, chunks, todo, parts, progress, done, len(chunks),
                        stall_timeout)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return parts


def load_results(out_dir) -> dict[str, np.ndarray]:
    """All finished runs as columns (sorted by ``run_id``).

    Every chunk file is read in full; with the folder's ``campaign.json`` it must hold exactly
    the run ids of its chunk. A damaged folder raises :class:`CampaignError` naming the file
    (rerunning the campaign recomputes a damaged chunk); a folder without chunks gives ``{}``.
    """
    import pyarrow as pa

    out = Path(out_dir)
    if not out.is_dir():
        raise CampaignError(f"out_dir {str(out)!r} is not a campaign folder "
                            f"({'a file' if out.exists() else 'it does not exist'})")
    meta_p = out / "campaign.json"
    meta = _read_meta(meta_p) if meta_p.exists() else None
    files = sorted((out / "parts").glob("chunk-*.parquet"))
    if not files:
        return {}
    tables = []
    for f in files:
        expected = None
        if meta is not None:
            k = _chunk_index(f.name)
            expected = (None if k is None else
                        _chunk_ids(k, meta["chunk_size"], meta["n_runs"]))
            if not expected:
                raise CampaignError(f"{f} is not a chunk of campaign {meta['name']!r} "
                                    f"({meta['n_runs']} runs); remove it")
        table, problem = _read_chunk(f, expected)
        if problem is not None:
            raise CampaignError(f"{f} {problem}; run the campaign again on {out} to "
                                "recompute it")
        tables.append(table)
    try:
        table = pa.concat_tables(tables, promote_options="default")
    except (pa.ArrowException, ValueError, TypeError) as exc:
        raise CampaignError(f"the chunks in {out / 'parts'} have incompatible columns: "
                            f"{exc}") from None
    run_id = table.column("run_id").to_numpy()
    if len(np.unique(run_id)) != len(run_id):
        raise CampaignError(f"{out / 'parts'} holds some run ids more than once")
    order = np.argsort(run_id, kind="stable")
    return {name: table.column(name).to_numpy(zero_copy_only=False)[order]
            for name in table.column_names}


def summarize(cols: dict[str, np.ndarray]) -> dict:
    """Count, and min / median / max of every numeric column."""
    out = {"runs": int(len(cols.get("run_id", [])))}
    for k, v in cols.items():
        if k == "run_id" or v.dtype.kind not in "fiub":
            continue
        v = v.astype(float)
        out[k] = {"min": float(np.min(v)), "median": float(np.median(v)),
                  "max": float(np.max(v)), "sum": float(np.sum(v))}
    return out


# -- built-in campaigns ----------------------------------------------------------------------
def _l2_task(params: dict) -> dict:
    """Time-domain ℓ2 ratio of the minimum-γ H∞ loop for one random δ/w sequence."""
    from .cases import data
    from .lmi import hinf_state_feedback

    sys = {"pressurizer": data.pressurizer_system, "unstable": data.unstable_system}[
        params["system"]]()
    des = _cached_design(params["system"], lambda: hinf_state_feedback(sys))
    rng = np.random.default_rng(params["seed"])
    x = np.zeros(sys.nx)
    zz = ww = 0.0
    for _ in range(int(params["steps"])):
        a = rng.uniform()
        m = sys.evaluate([a, 1 - a])
        w = rng.normal(size=sys.nw)
        u = des.K @ x
        z = m.C @ x + m.D1 @ w + m.D2 @ u
        x = m.A @ x + m.B1 @ w + m.B2 @ u
        zz += float(z @ z)
        ww += float(w @ w)
    ratio = float(np.sqrt(zz / ww))
    return {"l2_ratio": ratio, "gamma_bound": des.gamma,
            "bound_violations": int(ratio > des.gamma * (1 + 1e-9))}


_DESIGN_CACHE: dict = {}


def _cached_design(key, make):
    if key not in _DESIGN_CACHE:
        _DESIGN_CACHE[key] = make()
    return _DESIGN_CACHE[key]


BUILTIN_CAMPAIGNS = ("l2-pressurizer", "l2-unstable")


def builtin_campaign(name: str, n_runs: int, seed: int = 0,
                     steps: int | None = None) -> CampaignSpec:
    """Campaigns that need no case module: ``l2-pressurizer``, ``l2-unstable``.

    ``steps`` (default 400) is the horizon of one run.
    """
    if name not in BUILTIN_CAMPAIGNS:
        raise UnknownCampaignError(
            f"unknown built-in campaign {name!r}; built-in: {', '.join(BUILTIN_CAMPAIGNS)}")
    n_runs = _check_int("n_runs", n_runs, 1, MAX_RUNS)
    seed = _check_int("seed", seed, 0)
    steps = 400 if steps is None else _check_int("steps", steps, 1)
    system = name.split("-", 1)[1]
    runs = [{"system": system, "steps": steps, "seed": s} for s in run_seeds(seed, n_runs)]
    return CampaignSpec(name, _l2_task, runs)


#: A case module's ``KEY_sweep_spec(n_runs, seed, out_dir=None)`` is the campaign
#: ``CASE-KEY`` (e.g. ``unstable-lpv-lambda``, ``npp-M``).
SWEEP_SUFFIX = "_sweep_spec"


def _case_sweeps(mod) -> dict[str, Callable]:
    return {a[: -len(SWEEP_SUFFIX)]: getattr(mod, a) for a in dir(mod)
            if a.endswith(SWEEP_SUFFIX) and callable(getattr(mod, a))}


def available_campaigns() -> list[str]:
    """Built-in campaigns, every case with ``campaign_spec`` and every ``CASE-KEY`` sweep."""
    import importlib

    from . import cases

    names = list(BUILTIN_CAMPAIGNS)
    for cid, mod in cases.CASE_MODULES.items():
        m = importlib.import_module(mod)
        if hasattr(m, "campaign_spec"):
            names.append(cid)
        names += [f"{cid}-{key}" for key in sorted(_case_sweeps(m))]
    return names


def make_campaign(name: str, n_runs: int, seed: int = 0, out_dir=None, **kw) -> CampaignSpec:
    """The campaign called ``name`` (see :func:`available_campaigns`).

    ``out_dir`` is where a case campaign keeps the design its runs share. ``n_runs`` must be in
    ``[1, MAX_RUNS]`` and ``seed`` a non-negative integer (:class:`CampaignSettingsError`); an
    unknown name raises :class:`UnknownCampaignError` (also a ``KeyError``) listing the
    available ones.
    """
    from . import cases

    if not isinstance(name, str):
        raise CampaignSettingsError(f"name must be a campaign name (str), got {name!r}")
    # checked here, before a case module computes the design its runs share
    n_runs = _check_int("n_runs", n_runs, 1, MAX_RUNS)
    seed = _check_int("seed", seed, 0)
    if out_dir is not None and Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise CampaignSettingsError(f"out_dir {str(out_dir)!r} is a file, not a folder")
    if name in BUILTIN_CAMPAIGNS:
        return builtin_campaign(name, n_runs, seed, **kw)
    if name in cases.CASE_MODULES:
        mod = cases.load(name)
        if hasattr(mod, "campaign_spec"):
            return mod.campaign_spec(n_runs, seed, out_dir=out_dir, **kw)
    base, _, key = name.rpartition("-")
    if base in cases.CASE_MODULES:
        fn = _case_sweeps(cases.load(base)).get(key)
        if fn is not None:
            return fn(n_runs, seed, out_dir=out_dir, **kw)
    raise UnknownCampaignError(
        f"unknown campaign {name!r}; available: {', '.join(available_campaigns())}")


def plot_results(cols: dict[str, np.ndarray], path, max_panels: int = 6) -> Path | None:
    """Histograms of the result columns (not parameters) of a campaign, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, v in cols.items() if k not in ("run_id", "wall_s")
            and not k.startswith("param_") and v.dtype.kind in "fiub"][:max_panels]
    if not keys:
        return None
    fig, axs = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8), squeeze=False)
    for ax, k in zip(axs[0], keys, strict=False):
        v = cols[k].astype(float)
        ax.hist(v[np.isfinite(v)], bins=40, color="C0")
        ax.set_title(f"{k}\nmax {np.nanmax(v):.3g}", fontsize="small")
        ax.tick_params(labelsize="x-small")
    fig.suptitle(f"{len(cols['run_id'])} runs", fontsize="small")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path

"""Monte Carlo and sweep campaigns on Dask, resumable, results in a Parquet dataset.

A campaign is a list of runs (one dict of parameters each, including its own ``seed``) and a
task ``task(params) -> dict of scalars``. Runs are grouped in chunks; each chunk is executed
on a Dask worker (a :class:`distributed.LocalCluster` by default, or the cluster behind a
scheduler address) and written by the client as ``OUT/parts/chunk-NNNNNN.parquet`` with an
atomic rename. A chunk file exists only once all of its runs finished, so a campaign killed
mid-way and restarted skips the finished chunks and ends with every run present exactly once.
``OUT/campaign.json`` records the specification; resuming with another one is refused.

Every run's seed derives from the campaign seed and the run index only, so the results do not
depend on the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import LpvError


class CampaignError(LpvError, RuntimeError):
    """A campaign cannot start or resume (unreachable scheduler, mismatched specification)."""


@dataclass
class CampaignSpec:
    """What to run: a named task over a list of runs."""

    name: str
    task: Callable[[dict], dict]
    runs: list[dict]

    def fingerprint(self) -> str:
        body = json.dumps({"name": self.name, "runs": self.runs}, sort_keys=True, default=str)
        return hashlib.sha256(body.encode()).hexdigest()


def run_seeds(seed: int, n: int) -> list[int]:
    """Independent per-run seeds from one campaign seed (``numpy.random.SeedSequence``)."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]


def _run_chunk(task: Callable[[dict], dict], chunk: list[tuple[int, dict]]) -> list[dict]:
    rows = []
    for run_id, params in chunk:
        t0 = time.perf_counter()
        out = task(params)
        clash = [k for k in out if k in ("run_id", "wall_s") or k.startswith("param_")]
        if clash:
            raise CampaignError(f"campaign task returned reserved column names {clash}")
        row = {"run_id": run_id, **{f"param_{k}": v for k, v in params.items()}, **out,
               "wall_s": time.perf_counter() - t0}
        rows.append(row)
    return rows


def _write_chunk(path: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pylist(rows)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def _connect(workers: int, scheduler: str | None, timeout: float):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{timeout}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s: {exc}"
            ) from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_campaign(spec: CampaignSpec, out_dir, workers: int = 1, scheduler: str | None = None,
                 chunk_size: int = 20, progress: Callable[[int, int], None] | None = None,
                 timeout: float = 10.0, max_chunks: int | None = None, client=None) -> Path:
    """Execute (or resume) a campaign; returns the folder of the Parquet dataset.

    Parameters
    ----------
    spec : CampaignSpec
    out_dir : path
    workers : int
        Local Dask worker processes; ``0`` runs in this process (no Dask).
    scheduler : str, optional
        Address of an existing Dask scheduler (scales out to its cluster).
    chunk_size : int
        Runs per chunk (the unit of atomic writing and of resumption).
    max_chunks : int, optional
        Stop after this many new chunks (used to test resumption).
    client : distributed.Client, optional
        Use this client (and its cluster) instead of starting one; it is left open.
    """
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise CampaignError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    if not (isinstance(workers, int) and workers >= 0):
        raise CampaignError(f"workers must be a non-negative integer, got {workers!r}")
    out = Path(out_dir)
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    meta_p = out / "campaign.json"
    fp = spec.fingerprint()
    if meta_p.exists():
        try:
            meta = json.loads(meta_p.read_text())
        except json.JSONDecodeError as exc:
            raise CampaignError(f"{meta_p} is corrupt ({exc}); use another output folder") from None
        if meta.get("fingerprint") != fp:
            raise CampaignError(
                f"{out} holds campaign {meta.get('name')!r} with a different specification; "
                "use another output folder")
    else:
        meta = {"name": spec.name, "n_runs": len(spec.runs), "chunk_size": chunk_size,
                "fingerprint": fp}
        tmp = meta_p.with_name(meta_p.name + ".tmp")
        tmp.write_text(json.dumps(meta, indent=2))
        os.replace(tmp, meta_p)
    # on resume the stored chunking wins: chunk files are named by their index
    chunk_size = int(meta.get("chunk_size", chunk_size))
    chunks = [list(enumerate(spec.runs))[i:i + chunk_size]
              for i in range(0, len(spec.runs), chunk_size)]
    todo = [i for i in range(len(chunks)) if not (parts / f"chunk-{i:06d}.parquet").exists()]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    done = len(chunks) - len([i for i in range(len(chunks))
                              if not (parts / f"chunk-{i:06d}.parquet").exists()])
    if progress:
        progress(done, len(chunks))
    if not todo:
        return parts
    if workers == 0 and not scheduler and client is None:
        for i in todo:
            _write_chunk(parts / f"chunk-{i:06d}.parquet", _run_chunk(spec.task, chunks[i]))
            done += 1
            if progress:
                progress(done, len(chunks))
        return parts
    from distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = _connect(workers, scheduler, timeout)
    try:
        futs = {client.submit(_run_chunk, spec.task, chunks[i], pure=False): i for i in todo}
        for fut in as_completed(futs):
            i = futs[fut]
            _write_chunk(parts / f"chunk-{i:06d}.parquet", fut.result())
            done += 1
            if progress:
                progress(done, len(chunks))
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return parts


def load_results(out_dir) -> dict[str, np.ndarray]:
    """All finished runs as columns (sorted by ``run_id``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((Path(out_dir) / "parts").glob("chunk-*.parquet"))
    if not files:
        return {}
    table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="default")
    order = np.argsort(table.column("run_id").to_numpy())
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


def builtin_campaign(name: str, n_runs: int, seed: int = 0,
                     steps: int | None = None) -> CampaignSpec:
    """Campaigns that need no case module: ``l2-pressurizer``, ``l2-unstable``."""
    if name in ("l2-pressurizer", "l2-unstable"):
        system = name.split("-", 1)[1]
        runs = [{"system": system, "steps": steps or 400, "seed": s}
                for s in run_seeds(seed, n_runs)]
        return CampaignSpec(name, _l2_task, runs)
    raise KeyError(name)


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

    names = ["l2-pressurizer", "l2-unstable"]
    for cid, mod in cases.CASE_MODULES.items():
        m = importlib.import_module(mod)
        if hasattr(m, "campaign_spec"):
            names.append(cid)
        names += [f"{cid}-{key}" for key in sorted(_case_sweeps(m))]
    return names


def make_campaign(name: str, n_runs: int, seed: int = 0, out_dir=None, **kw) -> CampaignSpec:
    """The campaign called ``name`` (see :func:`available_campaigns`).

    ``out_dir`` is where a case campaign keeps the design its runs share.
    """
    from . import cases

    try:
        return builtin_campaign(name, n_runs, seed, **kw)
    except KeyError:
        pass
    if name in cases.CASE_MODULES:
        mod = cases.load(name)
        if hasattr(mod, "campaign_spec"):
            return mod.campaign_spec(n_runs, seed, out_dir=out_dir, **kw)
    base, _, key = name.rpartition("-")
    if base in cases.CASE_MODULES:
        fn = _case_sweeps(cases.load(base)).get(key)
        if fn is not None:
            return fn(n_runs, seed, out_dir=out_dir, **kw)
    raise KeyError(f"unknown campaign {name!r}; available: {', '.join(available_campaigns())}")


def sweep(values: Sequence, key: str, base: dict, seed: int = 0) -> list[dict]:
    """Runs of a parameter sweep: ``base`` with ``key`` set to each value (own seeds)."""
    return [{**base, key: v, "seed": s} for v, s in zip(values, run_seeds(seed, len(values)),
                                                      strict=True)]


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

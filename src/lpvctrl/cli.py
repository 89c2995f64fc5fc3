"""The ``lpvctrl`` command line."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from . import __version__, cases

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Constrained and robust control of LPV systems: reproduce, bench, export.")
console = Console()


def _version(value: bool):
    if value:
        console.print(f"lpvctrl {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """lpvctrl command line."""


def _fail(message: str) -> typer.Exit:
    """Print ``message`` as one ``error:`` line; the exit (code 2) for the caller to raise."""
    from rich.markup import escape

    console.print(f"[red]error:[/red] {escape(' '.join(message.split()))}", soft_wrap=True)
    return typer.Exit(2)


def _path_option(value: str, option: str) -> Path:
    """A path option as given on the command line: an empty string is refused (``Path("")``
    would silently mean the current folder)."""
    if not value.strip():
        raise _fail(f"{option} is empty: give a path")
    if "\x00" in value:
        raise _fail(f"{option} {value!r} contains a NUL character")
    return Path(value)


def _check_target_file(path: Path, option: str) -> Path:
    """A file the command will write at its end, checked before any work: not a directory,
    FIFO or device (writing a FIFO blocks until someone reads it), in a writable folder."""
    import stat

    try:
        st = path.stat()
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise _fail(f"{option} '{path}' cannot be used: {exc.strerror or exc}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise _fail(f"{option} '{path}' is {kind}")
    _check_out(path.parent if str(path.parent) else Path("."))
    return path


def _check_out(out: Path) -> Path:
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        console.print(f"[red]error:[/red] output folder {out} is not writable: {exc}")
        raise typer.Exit(2) from None
    return out


@app.command()
def reproduce(case: str = typer.Argument(..., help="Case id, or 'all'."),
              out: str = typer.Option("out", "--out", help="Output folder."),
              quick: bool = typer.Option(False, "--quick", help="Shorter horizons (smoke run).")):
    """Reproduce a thesis case study: figures and summary.json under OUT/CASE/."""
    names = cases.available() if case == "all" else [case]
    for n in names:
        if n not in cases.CASE_MODULES:
            known = ", ".join(cases.available()) or "(none yet)"
            console.print(f"[red]error:[/red] unknown case {n!r}; known cases: {known}, all")
            raise typer.Exit(2)
    out = _check_out(_path_option(out, "--out"))
    table = Table(title="lpvctrl reproduce")
    for col in ("case", "within tolerance", "time [s]"):
        table.add_column(col)
    failed = []
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total} cases"), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("reproduce", total=len(names))
        for n in names:
            mod = cases.load(n)
            progress.update(task, description=f"[bold]{n}[/bold]")
            console.print(f"[bold]{n}[/bold]: {mod.TITLE}")
            t0 = time.perf_counter()
            res = mod.run(out / n, quick=quick)
            dt = time.perf_counter() - t0
            table.add_row(n, "yes" if res.all_ok else "[red]no[/red]", f"{dt:.1f}")
            if not res.all_ok:
                failed.append(n)
            progress.advance(task)
    if not names:
        console.print("no case studies are available yet")
    console.print(table)
    index = {"cases": names, "failed_tolerance": failed}
    (out / "index.json").write_text(json.dumps(index, indent=2))
    if case == "all":
        from .report import build_markdown, build_report

        console.print(f"report: {build_report(out, names)}")
        console.print(f"table: {build_markdown(out, names)}")
    if failed:
        console.print(f"[yellow]cases with a value outside tolerance: {', '.join(failed)}[/yellow]")


@app.command()
def bench(json_file: str = typer.Option("out/bench.json", "--json", help="JSON output."),
          markdown: str = typer.Option(None, "--markdown", help="Also write this Markdown table."),
          quick: bool = typer.Option(False, "--quick", help="Fewer repetitions.")):
    """Run every benchmark with its baseline in the same run."""
    from . import bench as bench_mod

    # the output files are checked before the (minutes-long) run, not after it
    json_file = _check_target_file(_path_option(json_file, "--json"), "--json")
    if markdown is not None:
        markdown = _check_target_file(_path_option(markdown, "--markdown"), "--markdown")
    results = bench_mod.run_all(quick=quick, progress=console.print)
    json_file.write_text(json.dumps(results, indent=2))
    if markdown is not None:
        markdown.write_text(bench_mod.to_markdown(results))
    console.print(f"wrote {json_file}")


@app.command()
def campaign(case: str = typer.Argument(..., help="Campaign name (a case id or built-in)."),
             runs: int = typer.Option(100, "--runs", help="Number of runs."),
             workers: int = typer.Option(2, "--workers", help="Local Dask workers, 0 = none."),
             scheduler: str = typer.Option(None, "--scheduler",
                                           help="Dask scheduler address tcp://HOST:PORT."),
             out: str = typer.Option("out/campaign", "--out", help="Output folder."),
             seed: int = typer.Option(0, "--seed", help="Campaign seed (≥ 0)."),
             chunk_size: int = typer.Option(20, "--chunk-size", help="Runs per Parquet chunk."),
             connect_timeout: float = typer.Option(
                 10.0, "--connect-timeout",
                 help="Seconds allowed to reach and register with --scheduler.")):
    """Monte Carlo / sweep campaign on Dask; resumable; Parquet results and summary.json."""
    from . import campaign as camp

    def fail(exc: Exception):
        console.print(f"[red]error:[/red] {exc}")
        raise typer.Exit(2) from None

    # every argument is checked before a case module computes its design
    out = _path_option(out, "--out")
    try:
        camp.check_settings(n_runs=runs, workers=workers, chunk_size=chunk_size, seed=seed,
                            scheduler=scheduler, timeout=connect_timeout, out_dir=out, cli=True)
    except camp.CampaignError as exc:
        fail(exc)
    out = _check_out(out)
    try:
        spec = camp.make_campaign(case, runs, seed, out_dir=out)
        camp.run_campaign(spec, out, workers=workers, scheduler=scheduler, chunk_size=chunk_size,
                          timeout=connect_timeout,
                          progress=lambda d, n: console.print(f"chunks {d}/{n}"))
        cols = camp.load_results(out)
    except camp.CampaignError as exc:  # UnknownCampaignError included
        fail(exc)
    summary = camp.summarize(cols)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    fig = camp.plot_results(cols, out / "summary.png")
    if fig is not None:
        console.print(f"figure: {fig}")
    console.print_json(json.dumps(summary))


@app.command()
def design(case: str = typer.Argument(..., help="Case id."),
           save: str = typer.Option(..., "--save", help="Design file (.json, with .npz beside)."),
           quick: bool = typer.Option(False, "--quick", help="Faster, coarser design.")):
    """Compute the off-line design of a case study and save it (JSON + NPZ)."""
    from .errors import LpvError
    from .io import check_save_path, save_design

    if case not in cases.CASE_MODULES:
        known = ", ".join(cases.available()) or "(none yet)"
        console.print(f"[red]error:[/red] unknown case {case!r}; known cases: {known}")
        raise typer.Exit(2)
    mod = cases.load(case)
    if not hasattr(mod, "design"):
        console.print(f"[red]error:[/red] case {case!r} has no savable design")
        raise typer.Exit(2)
    # the target is checked before the design is computed (seconds to minutes)
    try:
        jpath, _ = check_save_path(_path_option(save, "--save"), "--save")
    except LpvError as exc:
        raise _fail(f"--save: {exc}") from None
    _check_out(jpath.parent)
    obj = mod.design(quick=quick)
    try:
        p = save_design(obj, save, meta={"case": case})
    except LpvError as exc:  # an unusable path, a design that fails its own check
        raise _error_exit(exc) from None
    console.print(f"saved {p} (+ {p.with_suffix('.npz').name})")


def _error_exit(exc: Exception) -> typer.Exit:
    """Print ``exc`` as one line (no wrapping, no markup from the message); the exit (code 2)
    for the caller to raise."""
    return _fail(str(exc))


export_app = typer.Typer(help="Export on-line control laws as code.", no_args_is_help=True)
app.add_typer(export_app, name="export")


@export_app.command("c")
def export_c(design_file: str = typer.Argument(..., help="A design saved by 'lpvctrl design'."),
             out: str = typer.Option("out/c", "--out", help="Output folder."),
             prefix: str = typer.Option(None, "--prefix", help="C identifier prefix.")):
    """Generate C99 code (static storage, no allocation) of an optimization-free law."""
    from .errors import LpvError
    from .export import export_law
    from .io import load_design

    try:
        out_dir = _path_option(out, "--out")
        obj = load_design(_path_option(design_file, "DESIGN_FILE"))
        files = export_law(obj, _check_out(out_dir), prefix)
    except LpvError as exc:  # every load/export refusal: DesignFormatError, DimensionError, ...
        raise _error_exit(exc) from None
    for f in files:
        console.print(f"wrote {f}")


if __name__ == "__main__":  # pragma: no cover
    app()

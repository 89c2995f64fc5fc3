"""The ``lpvctrl`` command line.

Entry point :func:`main` (the ``lpvctrl`` script). Every refused argument — a bad number, an
unknown name, an unusable path — ends the command *before* any computation with exit code 2
and one line ``error: ARGUMENT: what is wrong`` on stderr; never a traceback. An
:class:`~lpvctrl.errors.LpvError` raised by the computation itself (an infeasible design, a
failed chunk) is one ``error:`` line as well, with exit code 1.
"""

from __future__ import annotations

import json
import stat
import sys
import time
from collections.abc import Callable
from pathlib import Path

import typer
from rich.console import Console
from typer.core import TyperCommand

from . import __version__, cases

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Constrained and robust control of LPV systems: reproduce, bench, export.")
console = Console()
#: Errors go to stderr, one line each (soft_wrap: never wrapped at the terminal width).
err_console = Console(stderr=True, soft_wrap=True, highlight=False)


def _listing(title: str, names: Callable[[], list[str]]) -> type[TyperCommand]:
    """A command class whose ``--help`` ends with the valid names of its argument.

    The names are computed when the help is shown, not at import: listing the campaigns and
    the designs imports every case module (seconds), which no other command should pay for.
    """

    class _Listing(TyperCommand):
        @property
        def epilog(self) -> str:
            return f"{title}: {', '.join(names()) or '(none yet)'}."

        @epilog.setter
        def epilog(self, value) -> None:  # click's __init__ assigns it; the property wins
            pass

    return _Listing


def _design_cases() -> list[str]:
    return [n for n in cases.available() if hasattr(cases.load(n), "design")]


def _campaign_names() -> list[str]:
    from . import campaign as camp

    return camp.available_campaigns()


def _version(value: bool):
    if value:
        console.print(f"lpvctrl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")):
    """lpvctrl command line."""


def _fail(message: str, arg: str | None = None, code: int = 2) -> typer.Exit:
    """Print ``error: ARG: message`` as one line on stderr; the exit for the caller to raise.

    ``arg`` (the option or argument as the user typed it: ``--out``, ``CASE``) is prefixed
    unless the message starts with it already.
    """
    from rich.markup import escape

    msg = " ".join(str(message).split())
    if arg and not msg.startswith(arg):
        msg = f"{arg}: {msg}"
    err_console.print(f"[red]error:[/red] {escape(msg)}")
    return typer.Exit(code)


def _path_option(value: str, option: str) -> Path:
    """A path option as given on the command line: an empty string is refused (``Path("")``
    would silently mean the current folder), and so is a NUL character."""
    if not value.strip():
        raise _fail(f"{option} is empty: give a path")
    if "\x00" in value:
        raise _fail(f"{option} {value!r} contains a NUL character")
    return Path(value)


def _check_target_file(path: Path, option: str) -> Path:
    """A file the command will write at its end, checked before any work: not a directory,
    FIFO or device (writing a FIFO blocks until someone reads it), in a writable folder."""
    try:
        st = path.stat()
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise _fail(f"'{path}' cannot be used: {exc.strerror or exc}", option) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise _fail(f"'{path}' is {kind}", option)
    _check_out(path.parent if str(path.parent) else Path("."), option)
    return path


def _check_out(out: Path, option: str = "--out") -> Path:
    """An output folder: created if missing, and writable (probed), else refused."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise _fail(f"output folder '{out}' is not writable: {exc.strerror or exc}",
                    option) from None
    return out


def _unknown_case(case: str, with_all: bool) -> typer.Exit:
    known = ", ".join(cases.available()) or "(none yet)"
    return _fail(f"unknown case {case!r}; known cases: {known}{', all' if with_all else ''}",
                 "CASE")


@app.command(cls=_listing("Valid CASE names", lambda: [*cases.available(), "all"]))
def reproduce(case: str = typer.Argument(..., help="Case id, or 'all'."),
              out: str = typer.Option("out", "--out", help="Output folder."),
              quick: bool = typer.Option(False, "--quick", help="Shorter horizons (smoke run).")):
    """Reproduce a thesis case study: figures and summary.json under OUT/CASE/."""
    names = cases.available() if case == "all" else [case]
    for n in names:
        if n not in cases.CASE_MODULES:
            raise _unknown_case(n, with_all=True)
    out = _check_out(_path_option(out, "--out"))
    # imported here: they cost ~0.1 s of every `lpvctrl --help`
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
    from rich.table import Table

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
        # the table is regenerated, the page's explanatory sections are kept
        previous = markdown.read_text(encoding="utf-8") if markdown.is_file() else None
        markdown.write_text(bench_mod.with_sections(bench_mod.to_markdown(results), previous),
                            encoding="utf-8")
    console.print(f"wrote {json_file}")


@app.command(cls=_listing("Valid CASE names (campaigns)", _campaign_names))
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

    # every argument is checked before a case module computes its design
    if case not in camp.available_campaigns():
        raise _fail(f"unknown campaign {case!r}; available: "
                    f"{', '.join(camp.available_campaigns())}", "CASE")
    out = _path_option(out, "--out")
    try:
        camp.check_settings(n_runs=runs, workers=workers, chunk_size=chunk_size, seed=seed,
                            scheduler=scheduler, timeout=connect_timeout, out_dir=out, cli=True)
    except camp.CampaignError as exc:  # the message names the option (cli=True)
        raise _fail(str(exc)) from None
    out = _check_out(out)
    try:
        spec = camp.make_campaign(case, runs, seed, out_dir=out)
        camp.run_campaign(spec, out, workers=workers, scheduler=scheduler, chunk_size=chunk_size,
                          timeout=connect_timeout,
                          progress=lambda d, n: console.print(f"chunks {d}/{n}"))
        cols = camp.load_results(out)
    except camp.CampaignError as exc:  # an unreachable scheduler, a failed chunk, ...
        raise _fail(str(exc)) from None
    summary = camp.summarize(cols)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    fig = camp.plot_results(cols, out / "summary.png")
    if fig is not None:
        console.print(f"figure: {fig}")
    console.print_json(json.dumps(summary))


@app.command(cls=_listing("Valid CASE names (cases with a savable design)", _design_cases))
def design(case: str = typer.Argument(..., help="Case id."),
           save: str = typer.Option(..., "--save", help="Design file (.json, with .npz beside)."),
           quick: bool = typer.Option(False, "--quick", help="Faster, coarser design.")):
    """Compute the off-line design of a case study and save it (JSON + NPZ)."""
    from .errors import LpvError
    from .io import check_save_path, save_design

    if case not in cases.CASE_MODULES:
        raise _unknown_case(case, with_all=False)
    mod = cases.load(case)
    if not hasattr(mod, "design"):
        with_design = ", ".join(n for n in cases.available() if hasattr(cases.load(n), "design"))
        raise _fail(f"case {case!r} has no savable design; cases with one: {with_design}",
                    "CASE")
    # the target is checked before the design is computed (seconds to minutes)
    try:
        jpath, _ = check_save_path(_path_option(save, "--save"), "--save")
    except LpvError as exc:
        raise _fail(str(exc), "--save") from None
    _check_out(jpath.parent, "--save")
    obj = mod.design(quick=quick)
    try:
        p = save_design(obj, save, meta={"case": case})
    except LpvError as exc:  # a design that fails its own check (the path was checked)
        raise _fail(str(exc), code=1) from None
    console.print(f"saved {p} (+ {p.with_suffix('.npz').name})")


export_app = typer.Typer(help="Export on-line control laws as code.", no_args_is_help=True,
                         rich_markup_mode=None)
app.add_typer(export_app, name="export")


@export_app.command("c")
def export_c(design_file: str = typer.Argument(..., help="A design saved by 'lpvctrl design'."),
             out: str = typer.Option("out/c", "--out", help="Output folder."),
             prefix: str = typer.Option(None, "--prefix", help="C identifier prefix.")):
    """Generate C99 code (static storage, no allocation) of an optimization-free law."""
    from .errors import ArgumentError, LpvError
    from .export import export_law
    from .export.c import _check_prefix
    from .io import load_design

    if prefix is not None:
        try:
            _check_prefix(prefix)
        except LpvError as exc:
            raise _fail(str(exc), "--prefix") from None
    out_dir = _path_option(out, "--out")
    try:
        obj = load_design(_path_option(design_file, "DESIGN_FILE"))
    except LpvError as exc:  # DesignFormatError: missing, a directory, malformed, tampered
        raise _fail(str(exc), "DESIGN_FILE") from None
    try:
        files = export_law(obj, _check_out(out_dir), prefix)
    except LpvError as exc:  # no on-line law in the design, or the folder refused a file
        on_out = isinstance(exc, ArgumentError) and exc.argument == "out_dir"
        raise _fail(str(exc), "--out" if on_out else "DESIGN_FILE") from None
    for f in files:
        console.print(f"wrote {f}")


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Usage errors of the parser (an option that is not a number, an unknown option, a missing
    argument) become one ``error:`` line on stderr with code 2, like the commands' own
    refusals; an :class:`~lpvctrl.errors.LpvError` that escapes a computation is one line
    with code 1. Anything else is a bug and keeps its traceback.
    """
    from .errors import LpvError

    command = typer.main.get_command(app)
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        rc = command.main(args=args, prog_name="lpvctrl", standalone_mode=False)
    except typer.TyperException as exc:  # the parser's refusals (its ClickException family)
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError":  # `lpvctrl` or `lpvctrl export` alone
            print(ctx.get_help() if ctx is not None else str(exc))
            return 2
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        _fail(f"{message}{where}")
        return int(getattr(exc, "exit_code", 2))
    except typer.Abort:
        err_console.print("Aborted!")
        return 130
    except LpvError as exc:
        _fail(f"{type(exc).__name__}: {exc}", code=1)
        return 1
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

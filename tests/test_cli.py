from typer.testing import CliRunner

from lpvctrl import __version__
from lpvctrl.cli import app

runner = CliRunner()


def test_version():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and __version__ in r.stdout


def test_unknown_case_is_a_clear_error(tmp_path):
    r = runner.invoke(app, ["reproduce", "no-such-case", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown case 'no-such-case'" in " ".join(r.stdout.split())


def test_non_writable_output_folder(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = runner.invoke(app, ["reproduce", "all", "--out", str(f / "sub")])
    assert r.exit_code == 2 and "not writable" in " ".join(r.stdout.split())

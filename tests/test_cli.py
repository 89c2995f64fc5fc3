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


def test_export_c_from_saved_law(tmp_path):
    import numpy as np

    from lpvctrl.export import Type1Law
    from lpvctrl.io import save_design

    law = Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))], [np.array([[-0.1, -0.2]])] * 2)
    p = save_design(law, tmp_path / "law")
    r = runner.invoke(app, ["export", "c", str(p), "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.stdout
    assert (tmp_path / "c" / "lpv_type1.c").exists()
    # a design without an on-line law is refused clearly
    from lpvctrl.cases.data import unstable_system

    p2 = save_design(unstable_system(), tmp_path / "sys")
    r = runner.invoke(app, ["export", "c", str(p2), "--out", str(tmp_path / "c2")])
    assert r.exit_code == 2 and "no optimization-free" in " ".join(r.stdout.split())
    r = runner.invoke(app, ["export", "c", str(tmp_path / "missing.json")])
    assert r.exit_code == 2 and "does not exist" in " ".join(r.stdout.split())

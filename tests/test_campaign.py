import json

import numpy as np
import pytest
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
    assert r.exit_code == 2 and "unknown campaign" in " ".join(r.stdout.split())


def test_bad_campaign_settings(tmp_path):
    spec = camp.make_campaign("l2-unstable", 4, seed=0, steps=10)
    with pytest.raises(camp.CampaignError, match="chunk_size"):
        camp.run_campaign(spec, tmp_path, workers=0, chunk_size=0)
    assert not (tmp_path / "campaign.json").exists()  # nothing persisted by a refused start
    with pytest.raises(camp.CampaignError, match="cannot reach"):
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

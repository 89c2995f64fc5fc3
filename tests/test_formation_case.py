"""The `formation` case end to end (quick mode): summary.json, figures, GIF, benchmarks."""

import json

from lpvctrl import cases
from lpvctrl.cases import formation


def test_case_quick(tmp_path):
    assert "formation" in cases.available()
    res = formation.run(tmp_path, quick=True)
    d = json.loads((tmp_path / "summary.json").read_text())
    assert d["case"] == "formation" and d["all_within_tolerance"]
    m = d["metrics"]
    assert m["internal_dynamics"]["stable"]
    assert m["thesis_W"]["valid"] and m["certificate"]["lambda_star_embedding"] > 0
    five = m["five_vehicles"]
    assert five["S_non_increasing"] and five["final_formation_error_max"] < 0.5
    assert five["min_distance"] > 0
    rob = m["robustness_experiment"]["runs"]
    assert rob[0]["gain_over_bound"] < 1 and rob[0]["S_max_over_S0"] <= 1 + 1e-9
    assert rob[-1]["S_max_over_S0"] > 10          # far above the bound: destabilized
    for f in res.figures:
        assert (tmp_path / f).stat().st_size > 1000, f
    assert "formation.gif" in res.figures
    assert {"fig2_5_formation_mu.png", "fig2_6_motion.png", "fig2_7_w_vc_V.png",
            "fig2_8_inputs.png", "fig2_9_min_distance.png", "fig2_10_theta_v.png",
            "fig2_11_beta_r.png"} <= set(res.figures)
    assert res.assumptions


def test_benchmarks_registered():
    from lpvctrl import bench

    bench._load_all()
    assert {"formation_5_vehicles_60s", "formation_100_vehicles_20s"} <= set(bench.BENCHMARKS)

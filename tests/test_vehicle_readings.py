"""(3.61) as printed: readings and the stored Farkas certificate of infeasibility of (3.31c)."""

import json

import numpy as np
import pytest

from lpvctrl.cases import vehicle_yaw as vy
from lpvctrl.cases.vehicle_readings import (
    CERT_FILE,
    PROOF_BOUND,
    check_farkas,
    lmi_data,
    printed_certificate,
    reading_model,
)
from lpvctrl.errors import ArgumentError, DimensionError


@pytest.fixture(scope="module")
def printed():
    return printed_certificate()


def _stored_L():
    from pathlib import Path

    import lpvctrl.cases.vehicle_readings as vr

    d = json.loads((Path(vr.__file__).with_name(CERT_FILE)).read_text())
    return [np.array(L, dtype=float).reshape(len(L), -1) if len(L) else np.zeros((0, 0))
            for L in d["L"]]


def _fix(L, data):
    return [Lb if Lb.size else np.zeros((F.shape[0], 0)) for Lb, F in zip(L, data.F0, strict=True)]


def test_stored_certificate_proves_the_printed_data_infeasible(printed):
    c = printed["check"]
    assert c["proof"] is True
    assert c["B_proof"] >= PROOF_BOUND
    assert c["inner_F0_minus_margin_Z_worst"] < -0.99      # ⟨F0 − I, Z⟩ with tr Z = 1
    assert c["trace_Z"] == pytest.approx(1.0, abs=1e-9)
    assert c["min_eig_Z"] >= -1e-15                         # Z = L Lᵀ
    # |⟨F_k, Z⟩| summed: what limits B_proof = −⟨F0 − I, Z⟩ / ‖r‖₁
    assert c["residual_l1_worst"] <= 1.0 / PROOF_BOUND
    # it uses (3.31c) only: state-independent, (3.31b) block empty
    assert "3.31b" not in c["rank_per_block"]
    assert any(n.startswith("3.31c") for n in c["rank_per_block"])


@pytest.fixture(scope="module")
def data_half():
    """The LMI data of the case's model, σ = 0.5 (feasible: the controller runs on it)."""
    return lmi_data(vy.css_model(0.5), vy.X0 / np.linalg.norm(vy.X0), 0, vy.Q1, vy.R)


def test_certificate_is_rejected_for_the_feasible_scale(data_half):
    # the same Z checked against the σ = 0.5 data (a problem the case solves) is no proof
    chk = check_farkas(data_half, _fix(_stored_L(), data_half))
    assert chk["proof"] is False
    assert chk["residual_l1_worst"] > 10.0 / PROOF_BOUND


def test_certificate_is_rejected_for_the_case_default_reading():
    # the case runs the covering reading (σ ≈ 0.754); the literal reading's certificate must not
    # be a proof there (else the stored Z would not distinguish the two readings)
    data = lmi_data(vy.css_model(), vy.X0 / np.linalg.norm(vy.X0), 0, vy.Q1, vy.R)
    chk = check_farkas(data, _fix(_stored_L(), data))
    assert chk["proof"] is False


@pytest.fixture(scope="module")
def printed_data():
    from lpvctrl.cases.vehicle_readings import _printed_data

    return _printed_data()


def test_certificate_speaks_about_the_literal_reading(printed_data):
    data = printed_data
    ref = lmi_data(vy.css_model("printed"), vy.X0 / np.linalg.norm(vy.X0), 0, vy.Q1, vy.R)
    assert data.names == ref.names
    for a, b in zip(data.Fk, ref.Fk, strict=True):
        np.testing.assert_array_equal(a, b)
    assert vy.UNC_READINGS["printed"][0] == 1.0


def test_perturbed_certificate_is_rejected(printed_data):
    data = printed_data
    L = _fix(_stored_L(), data)
    b = next(i for i, n in enumerate(data.names) if n.startswith("3.31c") and L[i].size)
    L[b] = 1.5 * L[b]
    assert check_farkas(data, L)["proof"] is False


def test_check_farkas_validates_its_input(data_half):
    with pytest.raises(DimensionError, match="L must have"):
        check_farkas(data_half, [np.zeros((3, 0))])
    L = [np.zeros((F.shape[0], 0)) for F in data_half.F0]
    L[1] = np.full((L[1].shape[0], 1), np.nan)
    with pytest.raises(DimensionError, match=r"L\[1\]"):
        check_farkas(data_half, L)


def test_lmi_data_validates_its_input():
    pw = vy.css_model(1.0)
    with pytest.raises(DimensionError, match="x must be a finite vector"):
        lmi_data(pw, [np.nan, 0.0, 0.0], 0, vy.Q1, vy.R)
    with pytest.raises(ArgumentError, match="pw must be"):
        lmi_data("pw", vy.X0, 0, vy.Q1, vy.R)


def test_lmi_data_is_affine_and_matches_the_builders(data_half):
    # F(θ) from the decomposition equals the builders at a random θ
    from lpvctrl.cases.vehicle_readings import _unpack, _variables
    from lpvctrl.lmi.core import sym_block_np
    from lpvctrl.mpc import constraints as cons

    pw = vy.css_model(0.5)
    S = list(pw.transitions)
    theta = np.random.default_rng(0).normal(size=len(data_half.variables))
    Q, G, Y, lam, g = _unpack(pw, S, theta, _variables(pw, S))
    i, j = S[3]
    b = data_half.names.index(f"3.31c[{i},{j}]v0")
    c = pw.partition.cells[j].corner_ids[0]
    unc = pw.uncertainty
    ref = sym_block_np(cons.piecewise_vertex_blocks(
        pw.A_corner[c], pw.B_corner[c], G[j], Q[i], Q[j], Y[(i, j)], g,
        cons.psd_sqrt(vy.Q1, "Q1", definite=False, factor=True),
        cons.psd_sqrt(vy.R, "R", definite=True), unc.Bp, unc.Cq, unc.Dqu,
        cons.multiplier_blocks(lam[(i, j)], unc.blocks)))
    got = data_half.F0[b] + np.tensordot(theta, data_half.Fk[b], 1)
    assert np.allclose(got, ref, atol=1e-12)


def test_reading_model_names():
    with pytest.raises(ArgumentError, match="reading 'nope' is unknown"):
        reading_model("nope")
    pw = reading_model("folded-10%")
    assert np.allclose(pw.uncertainty.Dqu, 0.1 * vy.DQU)


def test_strict_3_31c_printed_infeasible_and_without_input_channel_feasible():
    from lpvctrl.cases.vehicle_readings import strict_3_31c

    assert strict_3_31c(reading_model("printed/CSS"), vy.Q1, vy.R)["strictly_feasible"] is False
    r = strict_3_31c(reading_model("diagnostic:Dqu=0"), vy.Q1, vy.R)
    assert r["strictly_feasible"] is True and r["max_abs_variable"] > 0

import json

import numpy as np
import pytest

import lpvctrl as lc
from lpvctrl.cases.data import unstable_system
from lpvctrl.io import DesignFormatError, _body_hash, load_design, save_design


@pytest.fixture(scope="module")
def design():
    return lc.hinf_state_feedback(unstable_system())


def test_roundtrip_hinf_design(tmp_path, design):
    p = save_design(design, tmp_path / "ka")
    d2 = load_design(p)
    np.testing.assert_array_equal(d2.K, design.K)
    np.testing.assert_array_equal(d2.P, design.P)
    assert d2.gamma == design.gamma and d2.certificate.ok
    assert d2.certificate.margins == design.certificate.margins


def test_roundtrip_system_and_nested(tmp_path):
    sys = unstable_system()
    obj = {"sys": sys, "gains": [np.eye(1, 2), np.ones((1, 2))], "lam": 15.0, "t": (1, "a"),
           "inf": float("inf")}
    out = load_design(save_design(obj, tmp_path / "x.json"))
    assert out["lam"] == 15.0 and out["t"] == (1, "a") and out["inf"] == float("inf")
    for a, b in zip(out["sys"].A, sys.A, strict=True):
        np.testing.assert_array_equal(a, b)
    assert out["sys"].dt == sys.dt and out["sys"].D2 is not None


def test_tampered_npz_is_detected(tmp_path, design):
    p = save_design(design, tmp_path / "ka")
    npz = p.with_suffix(".npz")
    raw = bytearray(npz.read_bytes())
    raw[-30] ^= 0xFF
    npz.write_bytes(bytes(raw))
    with pytest.raises(DesignFormatError, match="checksum"):
        load_design(p)


def test_wrong_version_and_kind(tmp_path, design):
    p = save_design(design, tmp_path / "ka")
    doc = json.loads(p.read_text())
    with pytest.raises(DesignFormatError, match="expected 'polytopic_system'"):
        load_design(p, expect_kind="polytopic_system")
    doc["version"] = 99
    p.write_text(json.dumps(doc))
    with pytest.raises(DesignFormatError, match="format version 99"):
        load_design(p)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DesignFormatError, match="not a JSON design"):
        load_design(tmp_path / "bad.json")
    with pytest.raises(DesignFormatError, match="does not exist"):
        load_design(tmp_path / "missing.json")


def test_pickled_npz_is_refused(tmp_path, design):
    p = save_design(design, tmp_path / "ka")
    doc = json.loads(p.read_text())
    import hashlib
    import io

    buf = io.BytesIO()
    np.savez(buf, a0=np.array([{"evil": 1}], dtype=object))
    raw = buf.getvalue()
    p.with_suffix(".npz").write_bytes(raw)
    doc["npz_sha256"] = hashlib.sha256(raw).hexdigest()
    doc["json_sha256"] = _body_hash(doc)  # a deliberate forger fixes both checksums
    p.write_text(json.dumps(doc))
    with pytest.raises(DesignFormatError, match="without pickle"):
        load_design(p)


def test_unregistered_object_is_refused(tmp_path):
    class Foo:
        pass

    with pytest.raises(DesignFormatError, match="register"):
        save_design({"x": Foo()}, tmp_path / "f")


def test_roundtrip_formation_design(tmp_path):
    from lpvctrl.cases.formation import design

    setup = design()
    out = load_design(save_design(setup, tmp_path / "formation"))
    np.testing.assert_array_equal(out.W, setup.W)
    np.testing.assert_array_equal(out.potential.targets, setup.potential.targets)
    np.testing.assert_array_equal(out.path.points, setup.path.points)
    assert out.path.length == pytest.approx(setup.path.length)
    assert out.motion == setup.motion and out.params == setup.params and out.k == setup.k


def test_roundtrip_invariant_set(tmp_path):
    from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X

    sys = unstable_system()
    K = lc.hinf_state_feedback(sys).K
    res = lc.max_d_invariant_set(sys, K, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    out = load_design(save_design(res, tmp_path / "Sa"))
    # rows are re-normalized (and ordered) on construction: the same set
    assert out.set.equals(res.set) and out.set.A.shape == res.set.A.shape
    assert out.iterations == res.iterations and out.converged
    # the loaded set is still d-invariant (checked again by LP, not trusted from the file)
    assert lc.verify_d_invariant(out.set, sys, K, W=UNSTABLE_W) <= res.eps


def test_json_edits_and_malformed_structure_are_detected(tmp_path, design):
    p = save_design(design, tmp_path / "ka")
    good = json.loads(p.read_text())
    doc = json.loads(p.read_text())
    doc["data"]["data"]["__dict__"]["gamma"] = 1e-6  # a naive edit of the certified gamma
    p.write_text(json.dumps(doc))
    with pytest.raises(DesignFormatError, match="its own checksum"):
        load_design(p)
    for mutate, match in [
        (lambda d: d.update(version=True), "format version True"),
        (lambda d: d.update(npz="../ka.npz"), "beside it"),
        (lambda d: d["data"].update(__kind__="polytope"), "declared kind"),
        (lambda d: d["data"]["data"]["__dict__"].update(extra=1), "cannot be rebuilt"),
    ]:
        doc = json.loads(json.dumps(good))
        mutate(doc)
        doc["json_sha256"] = _body_hash(doc)
        p.write_text(json.dumps(doc))
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def test_roundtrip_interpolation_design_and_c_export(tmp_path):
    from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X
    from lpvctrl.export import export_law
    from lpvctrl.interpolation import InterpolatingController, interpolation_design

    sys = unstable_system()
    Ka = lc.hinf_state_feedback(sys).K
    Kb = lc.hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X,
                                U=UNSTABLE_U).K
    des = interpolation_design(sys, [Ka, Ka, Kb], UNSTABLE_X, UNSTABLE_U, UNSTABLE_W, lam=15,
                               nested=True)
    out = load_design(save_design(des, tmp_path / "ip"))
    assert len(out.levels) == 3 and out.gamma_hat == des.gamma_hat
    x0 = np.array([0.5, -0.3])
    a, b = (InterpolatingController(design=d, mode="type2") for d in (des, out))
    a.reset(x0)
    b.reset(x0)
    np.testing.assert_allclose(a.step(x0), b.step(x0), atol=1e-12)
    files = export_law(out, tmp_path / "c")
    assert {f.suffix for f in files} == {".c", ".h"}
    # a saved set that is no longer invariant is refused on load
    p = save_design(des, tmp_path / "ip2")
    doc = json.loads(p.read_text())
    import io as _io

    with np.load(p.with_suffix(".npz"), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    key = doc["data"]["data"]["__dict__"]["levels"][-1]["__dict__"]["S_hat"]["data"][
        "__dict__"]["b"]["__array__"]
    arrays[key] = arrays[key] * 3.0  # a larger set: still invariant (linear), but outside (4.17)
    buf = _io.BytesIO()
    np.savez(buf, **arrays)
    p.with_suffix(".npz").write_bytes(buf.getvalue())
    import hashlib

    doc["npz_sha256"] = hashlib.sha256(buf.getvalue()).hexdigest()
    doc["json_sha256"] = _body_hash(doc)
    p.write_text(json.dumps(doc))
    with pytest.raises(DesignFormatError, match="not d-invariant in the constraints"):
        load_design(p)


def test_roundtrip_robust_mpc_settings(tmp_path):
    from lpvctrl import RobustMPC, UncertainSystem

    sys = unstable_system()
    mpc = RobustMPC(sys, np.eye(2), np.eye(1), u_max=[1.0])
    out = load_design(save_design(mpc, tmp_path / "mpc"))
    x = np.array([0.5, -0.2])
    a, b = mpc.solve(x), out.solve(x)
    np.testing.assert_allclose(a.F, b.F, rtol=1e-6, atol=1e-8)
    assert abs(a.gamma - b.gamma) <= 1e-6 * a.gamma
    usys = UncertainSystem(A=np.diag([0.9, 0.8]), B=[[0.0], [1.0]], Bp=np.eye(2) * 0.1,
                           Cq=np.eye(2), blocks=[1, 1], dt=1.0)
    m2 = load_design(save_design(RobustMPC(usys, np.eye(2), np.eye(1), u_max=[2.0]),
                                 tmp_path / "mpcB"))
    assert m2.algorithm == "B" and m2.sys.blocks == (1, 1)

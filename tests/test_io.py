import hashlib
import io
import json
import os
import threading
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lpvctrl as lc
import lpvctrl.io as lio
from lpvctrl.cases.data import UNSTABLE_U, UNSTABLE_W, UNSTABLE_X, unstable_system
from lpvctrl.io import (
    DesignFormatError,
    DesignVerificationError,
    _body_hash,
    load_design,
    save_design,
)


@pytest.fixture(scope="module")
def sys():
    return unstable_system()


@pytest.fixture(scope="module")
def design(sys):
    return lc.hinf_state_feedback(sys)


# -- helpers: a forger who edits the files and fixes both checksums exactly as io does ----------
def _arrays(p):
    with np.load(p.with_suffix(".npz"), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _forge(p, mutate_doc=None, mutate_arrays=None, npz_bytes=None):
    """Apply the edits, then recompute npz_sha256 and json_sha256 (as io computes them)."""
    doc = json.loads(p.read_text())
    if mutate_doc is not None:
        mutate_doc(doc)
    if npz_bytes is None:
        arrays = _arrays(p)
        if mutate_arrays is not None:
            mutate_arrays(doc, arrays)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        npz_bytes = buf.getvalue()
    p.with_suffix(".npz").write_bytes(npz_bytes)
    doc["npz_sha256"] = hashlib.sha256(npz_bytes).hexdigest()
    doc["json_sha256"] = _body_hash(doc)
    p.write_text(json.dumps(doc))
    return doc


def _body(node):
    """The field dict of an encoded record (a registered kind) or of an encoded plain dict."""
    return node["data"]["__dict__"] if "__kind__" in node else node["__dict__"]


def _fields(doc, *path):
    """The field dict reached from the design through ``path`` (field names, list indices)."""
    node = doc["data"]
    for key in path:
        node = _body(node)[key] if isinstance(key, str) else node[key]
    return _body(node)


def _key(doc, *path):
    """The NPZ key of the array at ``path`` (the last element names the array field)."""
    return _fields(doc, *path[:-1])[path[-1]]["__array__"]


def _set_array(*path, fn):
    def mutate(doc, arrays):
        k = _key(doc, *path)
        arrays[k] = fn(arrays[k])

    return mutate


# -- round trips --------------------------------------------------------------------------------
def test_roundtrip_hinf_design(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    d2 = load_design(p)
    np.testing.assert_array_equal(d2.K, design.K)
    np.testing.assert_array_equal(d2.P, design.P)
    assert d2.gamma == design.gamma and d2.certificate.ok
    # the margins are recomputed on load (same data, same arithmetic: the same numbers)
    assert d2.certificate.margins == design.certificate.margins


def test_hinf_design_needs_its_system(tmp_path, sys, design):
    with pytest.raises(DesignFormatError, match=r"certified_for=.*'sys'"):
        save_design(design, tmp_path / "ka")
    with pytest.raises(DesignFormatError, match="design itself"):
        save_design({"ka": design}, tmp_path / "ka", certified_for=None)
    with pytest.raises(DesignFormatError, match="unexpected \\['K'\\]"):
        save_design(design, tmp_path / "ka", certified_for={"sys": sys, "K": design.K})
    with pytest.raises(DesignFormatError, match="only used when saving"):
        save_design(sys, tmp_path / "s", certified_for={"sys": sys})
    # saved with the wrong system: refused before anything is written
    other = lc.PolytopicSystem(A=[2.0 * a for a in sys.A], B1=list(sys.B1), B2=list(sys.B2),
                               C=list(sys.C), D1=list(sys.D1), D2=list(sys.D2), dt=sys.dt)
    with pytest.raises(DesignVerificationError, match="BRL"):
        save_design(design, tmp_path / "wrong", certified_for={"sys": other})
    assert not (tmp_path / "wrong.json").exists() and not (tmp_path / "wrong.npz").exists()


def test_roundtrip_system_and_nested(tmp_path):
    sys = unstable_system()
    obj = {"sys": sys, "gains": [np.eye(1, 2), np.ones((1, 2))], "lam": 15.0, "t": (1, "a"),
           "inf": float("inf")}
    out = load_design(save_design(obj, tmp_path / "x.json"))
    assert out["lam"] == 15.0 and out["t"] == (1, "a") and out["inf"] == float("inf")
    for a, b in zip(out["sys"].A, sys.A, strict=True):
        np.testing.assert_array_equal(a, b)
    assert out["sys"].dt == sys.dt and out["sys"].D2 is not None


def test_roundtrip_formation_design(tmp_path):
    from lpvctrl.cases.formation import design

    setup = design()
    out = load_design(save_design(setup, tmp_path / "formation"))
    np.testing.assert_array_equal(out.W, setup.W)
    np.testing.assert_array_equal(out.potential.targets, setup.potential.targets)
    np.testing.assert_array_equal(out.path.points, setup.path.points)
    assert out.path.length == pytest.approx(setup.path.length)
    assert out.motion == setup.motion and out.params == setup.params and out.k == setup.k


def test_roundtrip_invariant_set(tmp_path, sys, design):
    K = design.K
    res = lc.max_d_invariant_set(sys, K, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    cf = dict(sys=sys, K=K, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    out = load_design(save_design(res, tmp_path / "Sa", certified_for=cf))
    # rows are re-normalized (and ordered) on construction: the same set
    assert out.set.equals(res.set) and out.set.A.shape == res.set.A.shape
    assert out.iterations == res.iterations and out.converged
    # the violation is the one recomputed on load by LP, not the stored number
    assert out.violation <= res.eps
    assert lc.verify_d_invariant(out.set, sys, K, W=UNSTABLE_W) <= res.eps
    with pytest.raises(DesignFormatError, match="InvariantSetResult needs"):
        save_design(res, tmp_path / "Sb")


def test_roundtrip_interpolation_design_and_c_export(tmp_path, sys, design):
    from lpvctrl.export import export_law
    from lpvctrl.interpolation import InterpolatingController, interpolation_design

    Ka = design.K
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
    p = save_design(des, tmp_path / "ip2")
    good = p.read_text(), p.with_suffix(".npz").read_bytes()

    def restore():
        p.write_text(good[0])
        p.with_suffix(".npz").write_bytes(good[1])

    # a saved set that is no longer invariant is refused on load
    # a larger Ŝ (and its set_result.set): still invariant (linear), but outside (4.17)
    def larger(doc, arrays):
        for path in (("levels", -1, "S_hat", "b"), ("levels", -1, "set_result", "set", "b")):
            _set_array(*path, fn=lambda b: 3.0 * b)(doc, arrays)

    _forge(p, mutate_arrays=larger)
    with pytest.raises(DesignVerificationError, match="not d-invariant in the constraints"):
        load_design(p)
    # Ŝ alone changed: no longer the set the algorithm returned
    restore()
    _forge(p, mutate_arrays=_set_array("levels", -1, "S_hat", "b", fn=lambda b: 0.5 * b))
    with pytest.raises(DesignVerificationError, match="level 2 set_result.set is not its S_hat"):
        load_design(p)
    # a lowered γ̂ of the top level fails the bounded-real LMIs of Σ3
    restore()
    _forge(p, mutate_doc=lambda d: _fields(d, "levels", -1).update(gamma=0.5 * des.gamma_hat))
    with pytest.raises(DesignVerificationError, match="bounded-real"):
        load_design(p)
    # a forged ε of the stored set_result cannot widen the tolerance of the LP re-check
    restore()
    _forge(p, mutate_doc=lambda d: _fields(d, "levels", -1, "set_result").update(eps=10.0))
    with pytest.raises(DesignVerificationError, match="MAX_SET_EPS"):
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


# -- tampered files of every kind: edited, both checksums recomputed, refused ------------------
def test_tampered_hinf_gain_is_refused(tmp_path, sys, design):
    """The issue's forgery: K := 0 (ρ(A) = 1.265, unstable loop), both hashes recomputed."""
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    _forge(p, mutate_arrays=_set_array("K", fn=np.zeros_like))
    with pytest.raises(DesignVerificationError, match=r"ka\.json.*BRL\[\d\] has margin -") as e:
        load_design(p)
    assert e.value.check.startswith("BRL") and e.value.margin < 0
    # a lowered γ, an indefinite P, a swapped system
    for mutate_doc, mutate_arrays, match in [
        (lambda d: _fields(d).update(gamma=0.5 * design.gamma), None, "BRL"),
        (None, _set_array("P", fn=lambda P: -P), "P is not positive definite"),
        (None, _set_array("P", fn=lambda P: P + np.array([[0, 1e-3], [0, 0]])), "symmetric"),
        (None, lambda d, a: a.update({_fields(d, "check", "sys")["A"][0]["__array__"]:
                                      3.0 * np.eye(2)}), "BRL"),
    ]:
        p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
        _forge(p, mutate_doc, mutate_arrays)
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def test_tampered_hinf_ellipsoid_is_refused(tmp_path, sys):
    kb = lc.hinf_state_feedback(sys, gamma=2.0, objective="logdet", X=UNSTABLE_X, U=UNSTABLE_U)
    cf = {"sys": sys, "X": UNSTABLE_X, "U": UNSTABLE_U}
    p = save_design(kb, tmp_path / "kb", certified_for=cf)
    out = load_design(p)
    assert {"X[0]", "U[0]"} <= set(out.certificate.margins) and out.certificate.ok
    # a larger stored X cannot hide the check: shrink X so the ellipsoid sticks out
    _forge(p, mutate_arrays=_set_array("check", "X", "b", fn=lambda b: 0.5 * b))
    with pytest.raises(DesignVerificationError, match=r"X\[\d\]"):
        load_design(p)


def test_legacy_hinf_record_without_system_is_refused(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    _forge(p, mutate_doc=lambda d: _fields(d).pop("check"))
    with pytest.raises(DesignVerificationError, match="lacks the data its certificate"):
        load_design(p)


def test_tampered_invariant_set_is_refused(tmp_path, sys, design):
    res = lc.max_d_invariant_set(sys, design.K, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    cf = dict(sys=sys, K=design.K, X=UNSTABLE_X, U=UNSTABLE_U, W=UNSTABLE_W)
    for mutate_doc, mutate_arrays, match in [
        # a smaller set: W pushes the successors out of it
        (None, _set_array("set", "b", fn=lambda b: 0.3 * b), "not d-invariant"),
        # a larger set: still invariant, but no longer inside X
        (None, _set_array("set", "b", fn=lambda b: 3.0 * b), "not d-invariant"),
        # another gain
        (None, _set_array("check", "K", fn=np.zeros_like), "not d-invariant"),
        # a forged tolerance
        (lambda d: _fields(d).update(eps=1.0), None, "MAX_SET_EPS"),
        (lambda d: _fields(d).update(eps={"__float__": "inf"}), None, "eps must be positive"),
    ]:
        p = save_design(res, tmp_path / "Sa", certified_for=cf)
        _forge(p, mutate_doc, mutate_arrays)
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def test_tampered_polytope_and_systems_are_refused(tmp_path, sys):
    box = lc.Polytope.box([-1, -2], [1, 2])
    cases = [
        (box, None, lambda d, a: a.update({_key(d, "b"): -np.ones(4)}), "empty"),
        (box, None, lambda d, a: a.update({_key(d, "A"): a[_key(d, "A")][:2],
                                           _key(d, "b"): a[_key(d, "b")][:2]}), "unbounded"),
        (box, None, lambda d, a: a.update({_key(d, "b"): np.full(4, np.nan)}), "NaN"),
        (sys, None, lambda d, a: a.update({_fields(d)["A"][-1]["__array__"]: np.eye(3)}),
         "A\\[\\d\\] has shape"),
        (sys, lambda d: _fields(d).update(dt=-1.0), None, "dt must be a positive"),
    ]
    usys = lc.UncertainSystem(A=np.diag([0.9, 0.8]), B=[[0.0], [1.0]], Bp=np.eye(2) * 0.1,
                              Cq=np.eye(2), blocks=[1, 1], dt=1.0)
    cases.append((usys, lambda d: _fields(d).update(blocks=[5, 5]), None, "block"))
    for i, (obj, mutate_doc, mutate_arrays, match) in enumerate(cases):
        p = save_design(obj, tmp_path / f"o{i}")
        load_design(p)
        _forge(p, mutate_doc, mutate_arrays)
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def test_tampered_c_laws_and_scaling_are_refused(tmp_path):
    from lpvctrl.export import GainScheduleLaw, Type1Law
    from lpvctrl.lmi.hinf import Scaling

    law = Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))], [np.array([[-0.1, -0.2]])] * 2)
    p = save_design(law, tmp_path / "law")
    _forge(p, mutate_arrays=lambda d, a: a.update({_fields(d)["gains"][1]["__array__"]:
                                                   np.ones((2, 2))}))
    with pytest.raises(DesignFormatError, match="gains\\[1\\] has shape"):
        load_design(p)
    for obj, change, match in [
        (GainScheduleLaw(2, 1, 10, 2), {"ell": 11}, "ell <= M"),
        (GainScheduleLaw(2, 1, 10, 2), {"nx": True}, "nx must be an integer"),
        (Scaling(1.0, 2.0, 0.5), {"su": -2.0}, "scaling.su must be positive"),
    ]:
        p = save_design(obj, tmp_path / "o")
        _forge(p, mutate_doc=lambda d, c=change: _fields(d).update(c))
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def test_tampered_formation_records_are_refused(tmp_path):
    from lpvctrl.cases.formation import design, design_certificate, thesis_vehicle

    p = save_design(design(), tmp_path / "f")
    _forge(p, mutate_arrays=lambda d, a: a.update({_key(d, "W"): -np.eye(2)}))
    with pytest.raises(DesignFormatError, match="positive definite"):
        load_design(p)
    cert = design_certificate()
    with pytest.raises(DesignFormatError, match="ErrorCertificate needs"):
        save_design(cert, tmp_path / "c")
    p = save_design(cert, tmp_path / "c", certified_for={"params": thesis_vehicle()})
    out = load_design(p)
    assert out.lambda_star == pytest.approx(cert.lambda_star) and out.lambda_star > 0
    for mutate_doc, mutate_arrays, match in [
        (None, _set_array("W", fn=lambda W: -W), "W is not positive definite"),
        # positive feedback of the yaw-rate error: no longer a Lyapunov matrix of Ā3(ρ)
        (None, _set_array("K", fn=lambda K: np.array([[0.0, 0.0], [0.0, 1e3]])), "λ\\* = "),
        (lambda d: _fields(d).update(v_max=1e4), None, "not the 'box' embedding"),
    ]:
        p = save_design(cert, tmp_path / "c", certified_for={"params": thesis_vehicle()})
        _forge(p, mutate_doc, mutate_arrays)
        with pytest.raises(DesignVerificationError, match=match):
            load_design(p)


def test_tampered_mpc_settings_are_refused(tmp_path, sys):
    mpc = lc.RobustMPC(sys, np.eye(2), np.eye(1), u_max=[1.0])
    p = save_design(mpc, tmp_path / "mpc")
    _forge(p, mutate_arrays=lambda d, a: a.update({_key(d, "u_max"): np.array([-1.0])}))
    with pytest.raises(DesignFormatError, match="u_max"):
        load_design(p)


def test_bare_certificate_is_refused(tmp_path, design):
    with pytest.raises(DesignFormatError, match="cannot be re-verified"):
        save_design(design.certificate, tmp_path / "c")
    p = save_design({"x": 1.0}, tmp_path / "c")
    _forge(p, mutate_doc=lambda d: d["data"]["__dict__"].update(
        x={"__kind__": "certificate", "data": {"__dict__": {"margins": {"__dict__": {"a": 1.0}}}}}))
    with pytest.raises(DesignVerificationError, match="bare 'certificate'"):
        load_design(p)


# -- integrity, versions, structure ------------------------------------------------------------
def test_tampered_npz_is_detected(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    npz = p.with_suffix(".npz")
    raw = bytearray(npz.read_bytes())
    raw[-30] ^= 0xFF
    npz.write_bytes(bytes(raw))
    with pytest.raises(DesignFormatError, match="checksum"):
        load_design(p)


def test_wrong_version_and_kind(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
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


def test_pickled_npz_is_refused(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    buf = io.BytesIO()
    np.savez(buf, a0=np.array([{"evil": 1}], dtype=object))
    _forge(p, npz_bytes=buf.getvalue())  # a deliberate forger fixes both checksums
    with pytest.raises(DesignFormatError, match="without pickle"):
        load_design(p)


def test_unregistered_object_is_refused(tmp_path):
    class Foo:
        pass

    with pytest.raises(DesignFormatError, match="register"):
        save_design({"x": Foo()}, tmp_path / "f")
    with pytest.raises(DesignFormatError, match="dtype <U1"):
        save_design({"x": np.array(["a"])}, tmp_path / "f")


def test_json_edits_and_malformed_structure_are_detected(tmp_path, sys, design):
    p = save_design(design, tmp_path / "ka", certified_for={"sys": sys})
    good = json.loads(p.read_text())
    doc = json.loads(p.read_text())
    doc["data"]["data"]["__dict__"]["gamma"] = 1e-6  # a naive edit of the certified gamma
    p.write_text(json.dumps(doc))
    with pytest.raises(DesignFormatError, match="its own checksum"):
        load_design(p)
    for mutate, match in [
        (lambda d: d.update(version=True), "format version True"),
        (lambda d: d.update(npz="../ka.npz"), "beside it"),
        (lambda d: d.update(npz=".."), "beside it"),
        (lambda d: d["data"].update(__kind__="polytope"), "declared kind"),
        (lambda d: d["data"]["data"]["__dict__"].update(extra=1), "cannot be rebuilt"),
        (lambda d: d.update(extra=1), "unexpected \\['extra'\\]"),
        (lambda d: _fields(d).update(gamma={"__float__": "1e-9"}), "non-finite float"),
        (lambda d: _fields(d).update(gamma={"__array__": "a0"}), "referenced twice"),
        (lambda d: _fields(d).update(gamma={"__array__": "a0", "x": 1}), "malformed entry"),
        (lambda d: _fields(d).update(gamma={"__kind__": ["x"], "data": 1}), "malformed kind"),
        (lambda d: _fields(d).update(gamma={"__kind__": "nope", "data": 1}), "unknown design"),
    ]:
        doc = json.loads(json.dumps(good))
        mutate(doc)
        doc["json_sha256"] = _body_hash(doc)
        p.write_text(json.dumps(doc))
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


# -- hostile files: refused with DesignFormatError naming the file, bounded work ---------------
def _valid_pair(tmp_path, name="law"):
    from lpvctrl.export import Type1Law

    law = Type1Law([np.eye(2) * 0.5], [np.ones((2, 1))], [np.array([[-0.1, -0.2]])])
    return save_design(law, tmp_path / name)


def test_directory_at_the_path_is_refused(tmp_path):
    (tmp_path / "d.json").mkdir()
    with pytest.raises(DesignFormatError, match=r"design file '.*d\.json' is a directory"):
        load_design(tmp_path / "d.json")
    p = _valid_pair(tmp_path)
    p.with_suffix(".npz").unlink()
    p.with_suffix(".npz").mkdir()
    with pytest.raises(DesignFormatError, match=r"array file '.*law\.npz' is a directory"):
        load_design(p)
    with pytest.raises(DesignFormatError, match="is a directory"):
        save_design({"x": 1}, p)  # law.npz is a directory: nothing can be written over it


def test_bad_paths_are_refused(tmp_path):
    for bad, match in [("", "path is empty"), (".", "does not name a file"),
                       ("a\x00b", "NUL"), (3, "str or os.PathLike")]:
        with pytest.raises(DesignFormatError, match=match):
            load_design(bad)
        with pytest.raises(DesignFormatError, match=match):
            save_design({"x": 1}, bad)
    with pytest.raises(DesignFormatError, match="expect_kind"):
        load_design(tmp_path / "x", expect_kind=3)


def test_npz_that_is_not_a_zip_is_refused(tmp_path):
    p = _valid_pair(tmp_path)
    _forge(p, npz_bytes=b"this is not a zip archive" * 10)
    with pytest.raises(DesignFormatError, match=r"law\.npz' is not a readable NPZ.*BadZipFile"):
        load_design(p)


def test_deeply_nested_json_is_refused(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text("[" * 100_000 + "]" * 100_000)  # RecursionError in the json module
    with pytest.raises(DesignFormatError, match=r"deep\.json.*nests deeper than MAX_JSON_DEPTH"):
        load_design(p)
    p.write_text("[" * 100 + "]" * 100)  # parses, then the iterative depth check refuses it
    with pytest.raises(DesignFormatError, match="nests deeper than MAX_JSON_DEPTH"):
        load_design(p)
    p.write_text('{"format": NaN}')
    with pytest.raises(DesignFormatError, match="NaN"):
        load_design(p)


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_symlinks_to_devices_are_refused(tmp_path):
    (tmp_path / "z.json").symlink_to("/dev/zero")
    with pytest.raises(DesignFormatError, match=r"z\.json' is a character device"):
        load_design(tmp_path / "z.json")
    p = _valid_pair(tmp_path)
    p.with_suffix(".npz").unlink()
    p.with_suffix(".npz").symlink_to("/dev/zero")
    with pytest.raises(DesignFormatError, match=r"law\.npz' is a character device"):
        load_design(p)
    # a symlink to a regular file is followed
    q = _valid_pair(tmp_path, "real")
    (tmp_path / "link.json").symlink_to(q)
    (tmp_path / "real.npz").rename(tmp_path / "real2.npz")
    (tmp_path / "real.npz").symlink_to(tmp_path / "real2.npz")
    assert load_design(tmp_path / "link.json").A[0][0, 0] == 0.5


def _npy_header(shape, descr="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": descr, "fortran_order": False, "shape": shape})
    return buf.getvalue()  # magic string and header


def _zip(members: dict, compression=zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def test_npy_header_declaring_a_huge_array_is_refused(tmp_path):
    p = _valid_pair(tmp_path)
    members = {f"{k}.npy": _save_npy(v).getvalue() for k, v in _arrays(p).items()}
    members["a0.npy"] = _npy_header((10**11,)) + b"\x00" * 64  # 800 GB declared, 64 B present
    _forge(p, npz_bytes=_zip(members))
    with pytest.raises(DesignFormatError,
                       match=r"law\.npz', member 'a0\.npy' declares shape \(100000000000,\)"):
        load_design(p)
    # a small declared shape with the wrong amount of data, a string dtype, a bad magic
    for member, match in [(_npy_header((3, 3)) + b"\x00" * 8, "holds 8 bytes"),
                          (_npy_header((2,), "<U4") + b"\x00" * 32, "dtype <U4"),
                          (b"\x93NUMPX" + b"\x00" * 40, "not a readable NPZ")]:
        members["a0.npy"] = member
        _forge(p, npz_bytes=_zip(members))
        with pytest.raises(DesignFormatError, match=match):
            load_design(p)


def _save_npy(a):
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf


def test_size_limits(tmp_path, monkeypatch):
    p = _valid_pair(tmp_path)
    monkeypatch.setattr(lio, "MAX_JSON_BYTES", 100)
    with pytest.raises(DesignFormatError, match=r"law\.json' has \d+ bytes, more than"):
        load_design(p)
    with pytest.raises(DesignFormatError, match="more than the limit of 100"):
        save_design({"x": 1.0}, tmp_path / "big")
    monkeypatch.undo()
    # a zip bomb: a few KiB on disk declaring 8 MiB uncompressed
    members = {f"{k}.npy": _save_npy(v).getvalue() for k, v in _arrays(p).items()}
    members["pad.npy"] = _npy_header((2**20,)) + bytes(2**23)
    bomb = _zip(members, zipfile.ZIP_DEFLATED)
    assert len(bomb) < 2**16
    _forge(p, npz_bytes=bomb)
    monkeypatch.setattr(lio, "MAX_NPZ_BYTES", 2**20)
    with pytest.raises(DesignFormatError, match="declares \\d+ uncompressed bytes"):
        load_design(p)
    monkeypatch.setattr(lio, "MAX_NPZ_BYTES", 2**30)
    monkeypatch.setattr(lio, "MAX_ARRAY_ELEMENTS", 2**10)
    with pytest.raises(DesignFormatError, match="more than MAX_ARRAY_ELEMENTS = 1024"):
        load_design(p)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_at_the_path_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    outcome = []

    def run():
        try:
            load_design(fifo)
        except Exception as exc:  # noqa: BLE001 - the outcome is checked below
            outcome.append(exc)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(20)
    if t.is_alive():  # release the blocked reader before failing
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        pytest.fail("load_design blocked on a FIFO")
    assert len(outcome) == 1 and isinstance(outcome[0], DesignFormatError)
    assert "f.json' is a FIFO (named pipe), not a regular file" in str(outcome[0])


# -- property: any bytes / any JSON either load (only if valid) or raise DesignFormatError -------
_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False,
                                                                      allow_infinity=False)
    | st.sampled_from(["a0", "a1", "inf", "nan", "polytope", "hinf_design", "__array__"]),
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.sampled_from(["__array__", "__float__", "__tuple__", "__dict__",
                                       "__kind__", "data", "A", "b", "K", "P", "x"]),
                      children, max_size=3)
    | st.builds(lambda k, d: {"__kind__": k, "data": {"__dict__": d}},
                st.sampled_from(sorted(["polytope", "hinf_design", "scaling", "type1_law",
                                        "polytopic_system", "gain_schedule_law",
                                        "invariant_set", "certificate", "reference_path"])),
                st.dictionaries(st.sampled_from(["A", "b", "K", "P", "gamma", "check", "sys",
                                                 "nx", "M"]), children, max_size=4)),
    max_leaves=12)


@pytest.fixture(scope="module")
def base_designs(tmp_path_factory, sys, design):
    """Valid (json text, npz bytes) pairs of cheap kinds, the seeds of the mutations."""
    from lpvctrl.export import GainScheduleLaw

    d = tmp_path_factory.mktemp("base")
    objs = [(design, {"sys": sys}), (lc.Polytope.box([-1, -2], [1, 2]), None),
            (GainScheduleLaw(2, 1, 10, 2), None), ({"sys": sys, "t": (1, 2.5)}, None)]
    out = []
    for i, (obj, cf) in enumerate(objs):
        p = save_design(obj, d / f"b{i}", certified_for=cf)
        out.append((p.read_text(), p.with_suffix(".npz").read_bytes()))
    return out


def _nodes(v, path=()):
    """Every (path) to a value inside a JSON document."""
    yield path
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _nodes(x, (*path, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _nodes(x, (*path, i))


def _load_or_format_error(p):
    try:
        load_design(p)
    except DesignFormatError as exc:  # names the file
        assert p.name in str(exc) or p.with_suffix(".npz").name in str(exc), str(exc)
    # anything else (TypeError, KeyError, RecursionError, ...) fails the property


_PROP = settings(max_examples=120, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])


@_PROP
@given(raw=st.binary(max_size=300))
def test_random_bytes_as_design_file(tmp_path, raw):
    p = tmp_path / "r.json"
    p.write_bytes(raw)
    _load_or_format_error(p)


@_PROP
@given(doc=_JSON)
def test_random_json_as_design_file(tmp_path, doc):
    p = tmp_path / "j.json"
    p.write_text(json.dumps(doc))
    _load_or_format_error(p)


@_PROP
@given(data=st.data())
def test_mutated_design_documents_load_only_if_valid(tmp_path, base_designs, data):
    """A forger's edit of any node of a valid design (checksums recomputed): the file loads,
    and then passed every check, or it is refused with DesignFormatError — nothing else."""
    text, raw = data.draw(st.sampled_from(base_designs))
    doc = json.loads(text)
    doc["npz"] = "m.npz"
    path = data.draw(st.sampled_from([q for q in _nodes(doc) if q]))
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = data.draw(_JSON)
    doc["json_sha256"] = _body_hash(doc)
    p = tmp_path / "m.json"
    p.with_suffix(".npz").write_bytes(raw)
    p.write_text(json.dumps(doc))
    _load_or_format_error(p)


@_PROP
@given(data=st.data())
def test_random_npz_bytes_with_fixed_checksum(tmp_path, base_designs, data):
    text, raw = data.draw(st.sampled_from(base_designs))
    if data.draw(st.booleans()):  # flip / cut bytes of a valid archive
        raw = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
        raw = bytes(raw[:data.draw(st.integers(0, len(raw)))])
    else:
        raw = data.draw(st.binary(max_size=400))
    doc = json.loads(text)
    doc.update(npz="n.npz", npz_sha256=hashlib.sha256(raw).hexdigest())
    doc["json_sha256"] = _body_hash(doc)
    p = tmp_path / "n.json"
    p.write_text(json.dumps(doc))
    p.with_suffix(".npz").write_bytes(raw)
    _load_or_format_error(p)

"""Saved designs: JSON + NPZ, versioned, never pickle.

A design is written as two files side by side::

    NAME.json   {"format": "lpvctrl-design", "version": 1, "kind": ..., "data": {...},
                 "npz": "NAME.npz", "npz_sha256": ...}
    NAME.npz    every array of the design, loaded with ``allow_pickle=False``

Arrays inside ``data`` are references ``{"__array__": key}`` into the NPZ. The JSON stores the
SHA-256 of the NPZ and of its own canonical body, so an edit of either file, or a mismatched
pair, is detected on load (an integrity check against accidents and naive edits, not a
signature). Every kind of
design object registers an encoder/decoder pair with :func:`register_kind`; dataclasses can
register with :func:`register_dataclass` and are encoded field by field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InfeasibleError, LpvError

FORMAT = "lpvctrl-design"
#: Format version written by this release; files of another version are refused.
FORMAT_VERSION = 1


class DesignFormatError(LpvError, ValueError):
    """A design file is malformed, tampered with, of an unknown kind or of another version."""


_KINDS: dict[str, tuple[type, Callable[[Any], dict], Callable[[dict], Any]]] = {}


def register_kind(kind: str, cls: type, encode: Callable[[Any], dict],
                  decode: Callable[[dict], Any]) -> None:
    """Register how objects of ``cls`` are saved (``encode``) and rebuilt (``decode``).

    ``encode(obj)`` returns a dict of plain values, arrays, lists/dicts of them or other
    registered objects; ``decode(dict)`` rebuilds the object.
    """
    _KINDS[kind] = (cls, encode, decode)


def register_dataclass(kind: str, cls: type, exclude: tuple[str, ...] = ()) -> None:
    """Register a dataclass: saved field by field (``exclude``d fields are dropped)."""

    def enc(obj):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
                if f.name not in exclude}

    def dec(d):
        return cls(**d)

    register_kind(kind, cls, enc, dec)


def _kind_of(obj) -> str | None:
    for kind, (cls, _, _) in _KINDS.items():
        if type(obj) is cls:
            return kind
    return None


class _Encoder:
    def __init__(self):
        self.arrays: dict[str, np.ndarray] = {}

    def __call__(self, v):
        if isinstance(v, np.ndarray):
            if v.dtype == object:
                raise DesignFormatError("object arrays cannot be saved (they would need pickle)")
            key = f"a{len(self.arrays)}"
            self.arrays[key] = v
            return {"__array__": key}
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        if isinstance(v, (int, np.integer)):
            return int(v)
        if isinstance(v, (float, np.floating)):
            f = float(v)
            return f if np.isfinite(f) else {"__float__": str(f)}
        if v is None or isinstance(v, str):
            return v
        if isinstance(v, tuple):
            return {"__tuple__": [self(x) for x in v]}
        if isinstance(v, list):
            return [self(x) for x in v]
        if isinstance(v, dict):
            if not all(isinstance(k, str) for k in v):
                raise DesignFormatError("only dicts with string keys can be saved")
            return {"__dict__": {k: self(x) for k, x in v.items()}}
        kind = _kind_of(v)
        if kind is None:
            raise DesignFormatError(
                f"objects of type {type(v).__name__} cannot be saved: register them with "
                "lpvctrl.io.register_kind")
        return {"__kind__": kind, "data": self(_KINDS[kind][1](v))}


def _decode(v, arrays):
    if isinstance(v, list):
        return [_decode(x, arrays) for x in v]
    if isinstance(v, dict):
        if "__array__" in v:
            key = v["__array__"]
            if key not in arrays:
                raise DesignFormatError(f"array {key!r} is missing from the NPZ file")
            return arrays[key]
        if "__float__" in v:
            return float(v["__float__"])
        if "__tuple__" in v:
            return tuple(_decode(x, arrays) for x in v["__tuple__"])
        if "__dict__" in v:
            return {k: _decode(x, arrays) for k, x in v["__dict__"].items()}
        if "__kind__" in v:
            kind = v["__kind__"]
            if kind not in _KINDS:
                _register_builtin_kinds()
            if kind not in _KINDS:
                raise DesignFormatError(f"unknown design kind {kind!r}")
            return _KINDS[kind][2](_decode(v["data"], arrays))
        raise DesignFormatError(f"malformed entry with keys {sorted(v)}")
    return v


def _paths(path) -> tuple[Path, Path]:
    p = Path(path)
    if p.suffix in (".json", ".npz"):
        p = p.with_suffix("")
    return p.with_suffix(".json"), p.with_suffix(".npz")


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _body_hash(doc: dict) -> str:
    body = {k: v for k, v in doc.items() if k != "json_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def save_design(obj, path, meta: dict | None = None) -> Path:
    """Save a design object to ``path`` (.json) and its arrays to the sibling .npz.

    Returns the path of the JSON file.
    """
    jpath, npath = _paths(path)
    jpath.parent.mkdir(parents=True, exist_ok=True)
    _register_builtin_kinds()
    enc = _Encoder()
    data = enc(obj)
    meta_enc = enc(meta or {})
    buf = io.BytesIO()
    np.savez(buf, **enc.arrays)
    raw = buf.getvalue()
    doc = {
        "format": FORMAT, "version": FORMAT_VERSION,
        "kind": data.get("__kind__") if isinstance(data, dict) else None,
        "meta": meta_enc, "data": data, "npz": npath.name,
        "npz_sha256": hashlib.sha256(raw).hexdigest(),
    }
    doc["json_sha256"] = _body_hash(doc)
    _atomic_write(npath, raw)
    _atomic_write(jpath, json.dumps(doc, indent=1, allow_nan=False).encode())
    return jpath


def load_design(path, expect_kind: str | None = None):
    """Load a design saved by :func:`save_design`.

    Raises
    ------
    DesignFormatError
        Missing/tampered files, another format version, an unknown or unexpected kind.
    """
    jpath, npath = _paths(path)
    try:
        doc = json.loads(jpath.read_text())
    except FileNotFoundError:
        raise DesignFormatError(f"design file {jpath} does not exist") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DesignFormatError(f"{jpath} is not a JSON design file: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise DesignFormatError(f"{jpath} is not an lpvctrl design file")
    if type(doc.get("version")) is not int or doc["version"] != FORMAT_VERSION:
        raise DesignFormatError(
            f"{jpath} has format version {doc.get('version')}; this lpvctrl reads version "
            f"{FORMAT_VERSION}")
    if expect_kind is not None and doc.get("kind") != expect_kind:
        raise DesignFormatError(f"{jpath} holds a {doc.get('kind')!r}, expected {expect_kind!r}")
    if doc.get("json_sha256") != _body_hash(doc):
        raise DesignFormatError(f"{jpath} does not match its own checksum (modified?)")
    data = doc.get("data")
    if not isinstance(data, dict) or data.get("__kind__") != doc.get("kind"):
        raise DesignFormatError(
            f"{jpath}: the data do not hold the declared kind {doc.get('kind')!r}")
    npz_name = doc.get("npz", npath.name)
    if not isinstance(npz_name, str) or Path(npz_name).name != npz_name:
        raise DesignFormatError(f"{jpath}: the array file must sit beside it, got {npz_name!r}")
    npath = jpath.with_name(npz_name)
    try:
        raw = npath.read_bytes()
    except FileNotFoundError:
        raise DesignFormatError(f"array file {npath} of {jpath} is missing") from None
    if hashlib.sha256(raw).hexdigest() != doc.get("npz_sha256"):
        raise DesignFormatError(f"{npath} does not match the checksum in {jpath} (modified?)")
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except ValueError as exc:
        raise DesignFormatError(f"{npath} cannot be read without pickle: {exc}") from None
    _register_builtin_kinds()
    try:
        return _decode(data, arrays)
    except DesignFormatError:
        raise
    except (TypeError, KeyError, ValueError, AttributeError, InfeasibleError) as exc:
        # InfeasibleError: a decoder re-verified a saved certificate and it failed
        raise DesignFormatError(f"{jpath} cannot be rebuilt: {type(exc).__name__}: {exc}") from None


_BUILTINS_DONE = False


def _register_builtin_kinds() -> None:
    """Register the design objects of lpvctrl (imports lazily to keep io light)."""
    global _BUILTINS_DONE
    if _BUILTINS_DONE:
        return
    _BUILTINS_DONE = True
    from .lmi.core import Certificate
    from .lmi.hinf import HinfDesign, Scaling
    from .systems import PolytopicSystem

    register_kind(
        "polytopic_system", PolytopicSystem,
        lambda s: {k: (None if getattr(s, k) is None else list(getattr(s, k)))
                   for k in ("A", "B1", "B2", "C", "D1", "D2")} | {"dt": s.dt},
        lambda d: PolytopicSystem(**d),
    )
    register_dataclass("certificate", Certificate)
    register_dataclass("scaling", Scaling)
    register_kind(
        "hinf_design", HinfDesign,
        lambda h: dict(K=h.K, gamma=h.gamma, P=h.P, certificate=h.certificate,
                       scaling=h.scaling),
        lambda d: HinfDesign(report=None, **d),
    )
    from .export.c import GainScheduleLaw, Type1Law

    register_dataclass("type1_law", Type1Law)
    _register_formation_kinds()
    from .sets.invariance import InvariantSetResult
    from .sets.polytope import Polytope

    register_kind("polytope", Polytope, lambda P: {"A": P.A, "b": P.b},
                  lambda d: Polytope(d["A"], d["b"]))
    register_dataclass("invariant_set", InvariantSetResult)
    from .interpolation.controller import InterpolationDesign

    register_kind("interpolation_design", InterpolationDesign, InterpolationDesign.to_record,
                  InterpolationDesign.from_record)
    from .mpc.kothare import RobustMPC
    from .systems import UncertainSystem

    register_kind("uncertain_system", UncertainSystem,
                  lambda u: dict(A=list(u.A), B=list(u.B), Bp=u.Bp, Cq=u.Cq, Dqu=u.Dqu,
                                 blocks=list(u.blocks), C=u.C, dt=u.dt),
                  lambda d: UncertainSystem(**d))
    register_kind("robust_mpc", RobustMPC, RobustMPC.to_record, RobustMPC.from_record)
    register_dataclass("gain_schedule_law", GainScheduleLaw)
    for hook in _EXTRA_REGISTRATIONS:
        hook()


def _register_formation_kinds() -> None:
    from .formation.inversion import ErrorCertificate
    from .formation.path import FrameMotion, ReferencePath
    from .formation.potential import FormationPotential
    from .formation.simulate import FormationSetup
    from .formation.vehicle import VehicleParameters

    register_dataclass("vehicle_parameters", VehicleParameters)
    register_dataclass("frame_motion", FrameMotion)
    register_dataclass("formation_potential", FormationPotential)
    register_dataclass("formation_error_certificate", ErrorCertificate)
    register_kind("reference_path", ReferencePath, lambda p: {"points": p.points},
                  lambda d: ReferencePath(d["points"]))
    # the benchmark-only gradient override is not part of a design
    register_dataclass("formation_setup", FormationSetup, exclude=("gradient",))


#: Callables run once on first use to register kinds of optional subpackages.
_EXTRA_REGISTRATIONS: list[Callable[[], None]] = []

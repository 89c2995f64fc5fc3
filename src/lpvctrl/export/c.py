"""C99 export of the optimization-free on-line laws.

* Type1 interpolating controller, step 3a of Algorithm 2 (4.20)::

      x̃ⁱ     = (A(δ_{k−1}) + B2(δ_{k−1}) K_i) x̂ⁱ_{k−1}
      v      = (x_k − Σ_j x̃ʲ) / m
      x̂ⁱ_k   = x̃ⁱ + v
      u_k    = Σ_i K_i x̂ⁱ_k

  Since ``Σ_j x̃ʲ = A x_{k−1} + B2 u_{k−1}`` when ``Σ x̂_{k−1} = x_{k−1}`` and
  ``u_{k−1} = Σ K_i x̂ⁱ_{k−1}``, this ``v`` is exactly (4.20)'s ``(x_k − A x_{k−1} − B2 u_{k−1})/m``.
  It is the numerically stable way to evaluate it: with the printed form the rounding residual
  ``Σ x̂ − x`` is propagated by the *open-loop* ``A(δ)`` and grows without bound on an unstable
  plant (measured: ~1e105 after 2000 steps of the unstable example), whereas here it is reset
  every step. The initial split x̂_0 (QP (4.19)) is computed on the host and passed to
  ``*_init``.
* Gain transition law (3.20): after a new gain ``F_to`` arrives (at i = k+ℓ, when ``F_from`` is
  still running), ``F(i) = F_from + (j / (M−ℓ)) (F_to − F_from)`` with ``j = i − k − ℓ``,
  clamped at ``j = M − ℓ``; ``u = F(i) x``.

The generated code uses static storage only (the design data are ``static const`` arrays and
the controller state is one ``static`` struct per law), allocates nothing and needs no libm.
Numbers are printed with 17 significant digits, so the C law reproduces the Python law to
rounding.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validation import as_matrix
from ..errors import DimensionError

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class Type1Law:
    """Data of the Type1 law (4.20): vertex matrices of A and B2 and the gains K_1..K_m."""

    A: list
    B2: list
    gains: list


@dataclass
class GainScheduleLaw:
    """Data of the gain transition law (3.20): dimensions, update period M and delay ℓ."""

    nx: int
    nu: int
    M: int
    ell: int


def export_law(law, out_dir, prefix: str | None = None) -> list[Path]:
    """Export a :class:`Type1Law`, a :class:`GainScheduleLaw`, or an object with a
    ``c_law()`` method returning one of them."""
    if hasattr(law, "c_law"):
        law = law.c_law()
    if isinstance(law, Type1Law):
        return export_type1(law.A, law.B2, law.gains, out_dir, prefix or "lpv_type1")
    if isinstance(law, GainScheduleLaw):
        return export_gain_schedule(law.nx, law.nu, law.M, law.ell, out_dir,
                                    prefix or "lpv_gsched")
    raise DimensionError(
        f"a {type(law).__name__} has no optimization-free on-line law to export "
        "(expected a Type1 interpolating design or a gain-transition schedule)")


def _check_prefix(prefix: str) -> str:
    if not _IDENT.match(prefix):
        raise DimensionError(f"prefix {prefix!r} is not a valid C identifier")
    return prefix


def _arr(name: str, a: np.ndarray) -> str:
    flat = np.asarray(a, dtype=float).ravel()
    if not np.all(np.isfinite(flat)):
        raise DimensionError(f"{name} contains NaN or inf")
    body = ", ".join(repr(float(v)) for v in flat)
    return f"static const double {name}[{flat.size}] = {{{body}}};\n"


def type1_reference_step(A_vertices, B2_vertices, gains, xhat, x, delta_prev):
    """NumPy reference of (4.20) in its drift-free form (the law the C code implements).

    Returns ``(xhat_k, u_k)``.
    """
    d = np.asarray(delta_prev, dtype=float)
    A = np.tensordot(d, np.asarray(A_vertices), axes=1)
    B = np.tensordot(d, np.asarray(B2_vertices), axes=1)
    m = len(gains)
    nx = A.shape[0]
    xh = np.asarray(xhat, dtype=float).reshape(m, nx)
    pred = np.stack([(A + B @ K) @ xh[i] for i, K in enumerate(gains)])
    new = pred + (np.asarray(x, dtype=float) - pred.sum(0)) / m
    u = sum(K @ new[i] for i, K in enumerate(gains))
    return new.ravel(), u


def export_type1(A_vertices, B2_vertices, gains, out_dir, prefix: str = "lpv_type1") -> list[Path]:
    """Write ``PREFIX.h`` and ``PREFIX.c`` implementing the Type1 law (4.20).

    API of the generated code::

        void PREFIX_init(const double xhat0[M*NX]);  /* x̂_0 from QP (4.19) */
        void PREFIX_u0(double u[NU]);                /* u_0 = Σ K_i x̂ⁱ_0 */
        void PREFIX_step(const double x[NX], const double delta_prev[NV], double u[NU]);
        const double *PREFIX_xhat(void);             /* current split x̂, M*NX entries */
    """
    prefix = _check_prefix(prefix)
    A_vertices = list(A_vertices)
    if not A_vertices:
        raise DimensionError("at least one vertex of A is needed")
    nx = as_matrix(A_vertices[0], "A[0]").shape[0]
    A_vertices = [as_matrix(a, f"A[{i}]", (nx, nx)) for i, a in enumerate(A_vertices)]
    nv = len(A_vertices)
    B2_vertices = list(B2_vertices)
    if len(B2_vertices) != nv:
        raise DimensionError(f"{len(B2_vertices)} B2 vertices for {nv} A vertices")
    nu = as_matrix(B2_vertices[0], "B2[0]", (nx, None)).shape[1]
    if nu == 0:
        raise DimensionError("B2 has no columns: there is no input to compute")
    B2_vertices = [as_matrix(b, f"B2[{i}]", (nx, nu)) for i, b in enumerate(B2_vertices)]
    gains = [as_matrix(k, f"gains[{i}]", (nu, nx)) for i, k in enumerate(gains)]
    m = len(gains)
    if m == 0:
        raise DimensionError("at least one gain is needed")
    P = prefix.upper()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    h = f"""/* Type1 interpolating controller (4.20), generated by lpvctrl. */
#ifndef {P}_H
#define {P}_H
#define {P}_NX {nx}
#define {P}_NU {nu}
#define {P}_NV {nv}
#define {P}_M {m}
void {prefix}_init(const double xhat0[{P}_M * {P}_NX]);
void {prefix}_u0(double u[{P}_NU]);
void {prefix}_step(const double x[{P}_NX], const double delta_prev[{P}_NV], double u[{P}_NU]);
const double *{prefix}_xhat(void);
#endif
"""
    c = [f'/* Type1 interpolating controller (4.20), generated by lpvctrl. */\n#include "{prefix}.h"\n\n']
    c.append(_arr(f"{prefix}_A", np.stack(A_vertices)))
    c.append(_arr(f"{prefix}_B", np.stack(B2_vertices)))
    c.append(_arr(f"{prefix}_K", np.stack(gains)))
    c.append(f"""
static struct {{
    double xhat[{P}_M * {P}_NX];
    double u0[{P}_NU];
}} {prefix}_state;

static void {prefix}_output(double u[{P}_NU])
{{
    int i, r, c;
    for (r = 0; r < {P}_NU; ++r) u[r] = 0.0;
    for (i = 0; i < {P}_M; ++i)
        for (r = 0; r < {P}_NU; ++r)
            for (c = 0; c < {P}_NX; ++c)
                u[r] += {prefix}_K[(i * {P}_NU + r) * {P}_NX + c] * {prefix}_state.xhat[i * {P}_NX + c];
}}

void {prefix}_init(const double xhat0[{P}_M * {P}_NX])
{{
    int j;
    for (j = 0; j < {P}_M * {P}_NX; ++j) {prefix}_state.xhat[j] = xhat0[j];
    {prefix}_output({prefix}_state.u0);
}}

void {prefix}_u0(double u[{P}_NU])
{{
    int r;
    for (r = 0; r < {P}_NU; ++r) u[r] = {prefix}_state.u0[r];
}}

const double *{prefix}_xhat(void) {{ return {prefix}_state.xhat; }}

void {prefix}_step(const double x[{P}_NX], const double delta_prev[{P}_NV], double u[{P}_NU])
{{
    double A[{P}_NX * {P}_NX], B[{P}_NX * {P}_NU], pred[{P}_M * {P}_NX], v[{P}_NX];
    int i, j, r, c, q;
    for (j = 0; j < {P}_NX * {P}_NX; ++j) A[j] = 0.0;
    for (j = 0; j < {P}_NX * {P}_NU; ++j) B[j] = 0.0;
    for (q = 0; q < {P}_NV; ++q) {{
        for (j = 0; j < {P}_NX * {P}_NX; ++j) A[j] += delta_prev[q] * {prefix}_A[q * {P}_NX * {P}_NX + j];
        for (j = 0; j < {P}_NX * {P}_NU; ++j) B[j] += delta_prev[q] * {prefix}_B[q * {P}_NX * {P}_NU + j];
    }}
    for (r = 0; r < {P}_NX; ++r) v[r] = x[r];
    for (i = 0; i < {P}_M; ++i) {{
        const double *K = &{prefix}_K[i * {P}_NU * {P}_NX];
        const double *xi = &{prefix}_state.xhat[i * {P}_NX];
        double ui[{P}_NU];
        for (q = 0; q < {P}_NU; ++q) {{
            double s = 0.0;
            for (c = 0; c < {P}_NX; ++c) s += K[q * {P}_NX + c] * xi[c];
            ui[q] = s;
        }}
        /* pred_i = A x̂ⁱ + B (K_i x̂ⁱ) = (A + B K_i) x̂ⁱ */
        for (r = 0; r < {P}_NX; ++r) {{
            double s = 0.0;
            for (c = 0; c < {P}_NX; ++c) s += A[r * {P}_NX + c] * xi[c];
            for (q = 0; q < {P}_NU; ++q) s += B[r * {P}_NU + q] * ui[q];
            pred[i * {P}_NX + r] = s;
            v[r] -= s;
        }}
    }}
    /* v = (x - Σ pred_i) / m : the estimated B1 w / m of (4.20) */
    for (r = 0; r < {P}_NX; ++r) v[r] /= (double){P}_M;
    for (i = 0; i < {P}_M; ++i)
        for (r = 0; r < {P}_NX; ++r) {prefix}_state.xhat[i * {P}_NX + r] = pred[i * {P}_NX + r] + v[r];
    {prefix}_output(u);
}}
""")
    hp, cp_ = out / f"{prefix}.h", out / f"{prefix}.c"
    hp.write_text(h)
    cp_.write_text("".join(c))
    return [hp, cp_]


def export_gain_schedule(nx: int, nu: int, M: int, ell: int, out_dir,
                         prefix: str = "lpv_gsched") -> list[Path]:
    """Write ``PREFIX.h``/``PREFIX.c`` implementing the gain transition law (3.20).

    API of the generated code::

        void PREFIX_set(const double F_from[NU*NX], const double F_to[NU*NX]); /* at i = k+ℓ */
        void PREFIX_step(const double x[NX], double u[NU]);  /* u = F(i) x, then i := i+1 */

    Gains are row-major ``NU × NX``. With ``M == ell`` the new gain applies at once.
    """
    prefix = _check_prefix(prefix)
    nx, nu, M, ell = int(nx), int(nu), int(M), int(ell)
    if nx <= 0 or nu <= 0:
        raise DimensionError(f"nx and nu must be positive, got {nx}, {nu}")
    if not 0 <= ell <= M or M <= 0:
        raise DimensionError(f"need 0 <= ell <= M and M > 0, got M={M}, ell={ell}")
    P = prefix.upper()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    span = M - ell
    h = f"""/* Gain transition law (3.20), generated by lpvctrl. */
#ifndef {P}_H
#define {P}_H
#define {P}_NX {nx}
#define {P}_NU {nu}
#define {P}_SPAN {span} /* M - ell */
void {prefix}_set(const double F_from[{P}_NU * {P}_NX], const double F_to[{P}_NU * {P}_NX]);
void {prefix}_step(const double x[{P}_NX], double u[{P}_NU]);
#endif
"""
    c = f"""/* Gain transition law (3.20), generated by lpvctrl. */
#include "{prefix}.h"

static struct {{
    double F_from[{P}_NU * {P}_NX];
    double F_to[{P}_NU * {P}_NX];
    int j; /* steps since the new gain arrived: i - k - ell */
}} {prefix}_state;

void {prefix}_set(const double F_from[{P}_NU * {P}_NX], const double F_to[{P}_NU * {P}_NX])
{{
    int q;
    for (q = 0; q < {P}_NU * {P}_NX; ++q) {{
        {prefix}_state.F_from[q] = F_from[q];
        {prefix}_state.F_to[q] = F_to[q];
    }}
    {prefix}_state.j = 0;
}}

void {prefix}_step(const double x[{P}_NX], double u[{P}_NU])
{{
    int r, c;
    double t;
    if ({P}_SPAN <= 0 || {prefix}_state.j >= {P}_SPAN) t = 1.0;
    else t = (double){prefix}_state.j / (double){P}_SPAN;
    for (r = 0; r < {P}_NU; ++r) {{
        double s = 0.0;
        for (c = 0; c < {P}_NX; ++c) {{
            int q = r * {P}_NX + c;
            double f = {prefix}_state.F_from[q] + t * ({prefix}_state.F_to[q] - {prefix}_state.F_from[q]);
            s += f * x[c];
        }}
        u[r] = s;
    }}
    if ({prefix}_state.j < {P}_SPAN) {prefix}_state.j += 1;
}}
"""
    hp, cp_ = out / f"{prefix}.h", out / f"{prefix}.c"
    hp.write_text(h)
    cp_.write_text(c)
    return [hp, cp_]


def gain_schedule_reference(F_from, F_to, j: int, M: int, ell: int) -> np.ndarray:
    """NumPy reference of (3.20): the gain ``j`` steps after the new gain arrived."""
    span = M - ell
    t = 1.0 if span <= 0 or j >= span else j / span
    return np.asarray(F_from) + t * (np.asarray(F_to) - np.asarray(F_from))

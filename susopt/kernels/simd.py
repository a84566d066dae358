"""C source that runs a CasADi SX step function on vectors of designs.

:func:`loop` writes one C function that, for groups of :data:`LANES`
designs at a time, repeats an SX function ``step(x, a, w, k, p, c, h) ->
(x_next, a_next)`` over a horizon of N steps, then applies ``last(x, a, w, k,
p, c, h) -> a_final`` once. Every SX instruction becomes one statement on a
GCC/Clang vector of LANES doubles (``__attribute__((vector_size))``, one
register: the compiler emits AVX-512, AVX2 or NEON operations, whatever
``-march`` gives), so each design goes through exactly the scalar IEEE
operations of the SX algorithm, in its order (compiled with ``-ffp-contract=off``: no fused
multiply-adds). Instructions that depend only on the per-design inputs
(``p``, ``c``, ``h`` and constants) are computed once per group before the
time loop.

Why not CasADi's own code generation: the per-operation loops of an MX
function replayed on columns of designs, rolled with ``mapaccum``, ran at
9,700 quarter-car designs/s on two cores (trajectories out, metrics after in
numpy: 5,000/s); this loop, with the state in vector registers over the
whole horizon and the metrics streamed, runs at 36,000/s on the same machine
(``benchmarks/bench_sweep.py``).

Inputs of the generated function (all doubles; per-design arrays are
column-major n_designs × size with column stride ``stride``)::

    void NAME(long start, long count, long stride, long n_steps, double h,
              const double *X0,   /* nx, shared initial state              */
              const double *W,    /* n_steps × nw, row k: step k's inputs  */
              const double *wN,   /* nw_last, the last sample's inputs     */
              const double *P,    /* per design: np parameters             */
              const double *C,    /* per design: nc context values         */
              const double *A0,   /* na, shared initial accumulators       */
              double *R)          /* per design: na results                */

With a road per design (``road``: :class:`susopt.kernels.conditions.DesignRoads`)
``W`` and ``wN`` give way to the stage times and the road's tables, and the
road's fields come last::

              const double *T,    /* n_steps × 3: t_k, t_k + h/2, (t_k + h)⁻ */
              const double *D,    /* the road's tables (ISO 8608 profiles)  */
              ...                 /* P, C, A0, R as above                   */
              const double *Q)    /* per design: the road's fields          */

Designs ``start .. start + count`` (``count`` a multiple of LANES) are
computed; ``k`` is the step index as a double.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca


def vector_doubles() -> int:
    """Doubles in one vector register of this machine's widest SIMD unit (what
    ``-march=native`` compiles for): 8 with AVX-512, 4 with AVX/AVX2, 2
    otherwise (SSE2, NEON)."""
    import platform
    try:
        flags = set(" ".join(l for l in Path("/proc/cpuinfo").read_text().splitlines()
                             if l.startswith(("flags", "Features"))).split())
    except OSError:
        return 4 if platform.machine().lower() in ("x86_64", "amd64") else 2
    return 8 if "avx512f" in flags else 4 if "avx" in flags else 2


LANES = vector_doubles()
"""Designs per vector: one register. Measured on the quarter car: with
AVX-512 (2 cores) 8 lanes 40,000 designs/s, 16 lanes 22,000, 32 lanes 22,000;
with AVX2 (2 cores of an AMD EPYC) 4 lanes 8,500 designs/s per core, 8 lanes
7,300, and on a road per design 4,000 against 1,270 (longer vectors spill the
state out of the registers)."""

X, A, W, K, P, C, H = range(7)
"""Input positions of the step and last functions."""

_BINARY = {"ADD": "{0} + {1}", "SUB": "{0} - {1}", "MUL": "{0} * {1}", "DIV": "{0} / {1}",
           "LIFT": "{0}", "PRINTME": "{0}", "LT": "mask({0} < {1})", "LE": "mask({0} <= {1})",
           "EQ": "mask({0} == {1})", "NE": "mask({0} != {1})", "AND": "mask(({0} != 0) & ({1} != 0))",
           "OR": "mask(({0} != 0) | ({1} != 0))", "IF_ELSE_ZERO": "pick({0} != 0, {1}, ZERO)",
           "FMAX": "pick(({0} > {1}) | ({1} != {1}), {0}, {1})",
           "FMIN": "pick(({0} < {1}) | ({1} != {1}), {0}, {1})"}
_UNARY = {"NEG": "-{0}", "TWICE": "{0} + {0}", "SQ": "{0} * {0}", "ASSIGN": "{0}", "INV": "ONE / {0}",
          "FABS": "(vd)((vi){0} & ABS)", "NOT": "mask({0} == 0)", "SIGN": "pick({0} != {0}, {0}, mask({0} > 0) - mask({0} < 0))"}
_LANEWISE_UNARY = {"SQRT": "sqrt", "EXP": "exp", "LOG": "log", "SIN": "sin", "COS": "cos", "TAN": "tan",
                   "ASIN": "asin", "ACOS": "acos", "ATAN": "atan", "SINH": "sinh", "COSH": "cosh",
                   "TANH": "tanh", "ASINH": "asinh", "ACOSH": "acosh", "ATANH": "atanh", "ERF": "erf",
                   "FLOOR": "floor", "CEIL": "ceil", "LOG1P": "log1p", "EXPM1": "expm1"}
_LANEWISE_BINARY = {"POW": "pow", "CONSTPOW": "pow", "ATAN2": "atan2", "FMOD": "fmod", "COPYSIGN": "copysign",
                    "HYPOT": "hypot", "REMAINDER": "remainder"}


def _by_operation(table: dict) -> dict:
    """Keyed by CasADi's operation codes (those this CasADi version has)."""
    return {getattr(ca, f"OP_{k}"): v for k, v in table.items() if hasattr(ca, f"OP_{k}")}


# vector expressions; C math functions applied lane by lane
_BINARY, _UNARY = _by_operation(_BINARY), _by_operation(_UNARY)
_LANEWISE_UNARY, _LANEWISE_BINARY = _by_operation(_LANEWISE_UNARY), _by_operation(_LANEWISE_BINARY)

PRELUDE = """#include <math.h>
#include <string.h>
typedef double vd __attribute__((vector_size({bytes})));
typedef long long vi __attribute__((vector_size({bytes})));
#define L {lanes}
static inline vd bc(double v) {{ vd r; for (int j = 0; j < L; ++j) r[j] = v; return r; }}
static inline vd load(const double *s) {{ vd r; memcpy(&r, s, sizeof r); return r; }}
static inline void store(double *d, vd v) {{ memcpy(d, &v, sizeof v); }}
#define ZERO ((vd){{0}})
#define ONE bc(1.0)
#define ABS (~(vi)bc(-0.0))
#define mask(m) ((vd)((vi)ONE & (m)))
#define pick(m, a, b) ((vd)(((m) & (vi)(a)) | (~(m) & (vi)(b))))
"""
"""The head of the generated C (``.format(bytes=8 * lanes, lanes=lanes)``): the
vector types ``vd`` (doubles) and ``vi`` (lane masks) and their helpers."""


class Unsupported(ValueError):
    """An SX operation without a vector form here (the caller falls back to CasADi)."""


def statements(f: ca.Function, names: dict, varying: set[int], tag: str):
    """(invariant statements, varying statements, output names) of ``f``.

    ``names[i]`` maps non-zero j of input i to a C expression; inputs in
    ``varying`` change every step. Outputs: ``out[i][j]`` the C expression of
    non-zero j of output i."""
    work: dict[int, tuple[str, bool]] = {}  # work slot -> (C expression, varies)
    pre, body = [], []
    out = [[None] * f.nnz_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, i_in, i_out = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = (names[i_in[0]](i_in[1]), i_in[0] in varying)
            continue
        if op == ca.OP_OUTPUT:
            out[i_out[0]][i_out[1]] = work[i_in[0]][0]
            continue
        var = f"{tag}{k}"
        if op == ca.OP_CONST:
            value = float(f.instruction_constant(k))
            expr, varies = f"bc({value!r})" if value == value else "bc(NAN)", False
            if value in (float("inf"), float("-inf")):
                expr = "bc(INFINITY)" if value > 0 else "bc(-INFINITY)"
        else:
            args = [work[i][0] for i in i_in]
            varies = any(work[i][1] for i in i_in)
            if op in _BINARY:
                expr = _BINARY[op].format(*args)
            elif op in _UNARY:
                expr = _UNARY[op].format(*args)
            elif op in _LANEWISE_UNARY or op in _LANEWISE_BINARY:
                fn = _LANEWISE_UNARY.get(op) or _LANEWISE_BINARY[op]
                lane = ", ".join(f"{a}[j]" for a in args)
                (body if varies else pre).append(
                    f"vd {var}; for (int j = 0; j < L; ++j) {var}[j] = {fn}({lane});")
                work[i_out[0]] = (var, varies)
                continue
            else:
                raise Unsupported(f"operation {op} of {f.name()} has no vector form")
        (body if varies else pre).append(f"const vd {var} = {expr};")
        work[i_out[0]] = (var, varies)
    return pre, body, out


def loop(step: ca.Function, last: ca.Function, name: str, lanes: int = LANES, road=None) -> str:
    """C source of ``name`` (see the module docstring) for SX Functions
    ``step`` (x, a, w, k, p, c, h) -> (x_next, a_next) and ``last`` (x, a,
    w, k, p, c, h) -> a_final. With ``road`` (a
    :class:`susopt.kernels.conditions.DesignRoads`), ``w`` are its road
    samples at the three stage times (``last``: at the last one), computed
    per design inside the loop from the stage times T and the fields Q.
    Raises :class:`Unsupported` for an operation without a vector form."""
    nx, na = step.nnz_in(X), step.nnz_in(A)
    nw = step.nnz_in(W)
    stages = [road.c_stage(f"tk[{s}]", str(s)) for s in range(3)] if road else []
    final = road.c_stage("tk[2]", "L") if road else None

    def names(w_array):
        def w(j):
            if road is None:
                return f"bc({w_array}[{j}])"
            if w_array == "w":
                return stages[j // road.n_samples][2][j % road.n_samples]
            return final[2][j]

        return {X: lambda j: f"x{j}", A: lambda j: f"a{j}", W: w,
                K: lambda j: "kk", P: lambda j: f"p{j}", C: lambda j: f"c{j}", H: lambda j: "hh"}

    pre, body, (xn, an) = statements(step, names("w"), {X, A, W, K}, "s")
    pre_last, body_last, (af,) = statements(last, names("wN"), {X, A, W, K}, "f")
    shared = "const double *W, const double *wN" if road is None else "const double *T, const double *D"
    lines = [PRELUDE.format(bytes=8 * lanes, lanes=lanes), road.c_prelude() if road else "",
             f"void {name}(long start, long count, long stride, long n_steps, double h, const double *X0,",
             f"          {shared}, const double *P, const double *C,",
             "          const double *A0, double *R" + (", const double *Q) {" if road else ") {"),
             "  const vd hh = bc(h);",
             "  for (long g = start; g < start + count; g += L) {"]
    lines += [f"    const vd p{j} = load(P + {j} * stride + g);" for j in range(step.nnz_in(P))]
    lines += [f"    const vd c{j} = load(C + {j} * stride + g);" for j in range(step.nnz_in(C))]
    lines += [f"    vd x{j} = bc(X0[{j}]);" for j in range(nx)]
    lines += [f"    vd a{j} = bc(A0[{j}]);" for j in range(na)]
    if road:
        lines += ["    " + s for s in road.c_group()]
        lines += ["    " + s for stage in (*stages, final) for s in stage[0]]
    lines += ["    " + s for s in pre]
    lines += ["    for (long k = 0; k < n_steps; ++k) {",
              f"      const double *w = W + k * {nw};" if road is None else "      const double *tk = T + 3 * k;",
              "      const vd kk = bc((double)k);"]
    lines += ["      " + s for stage in stages for s in stage[1]]
    lines += ["      " + s for s in body]
    lines += [f"      const vd xn{j} = {e};" for j, e in enumerate(xn)]
    lines += [f"      const vd an{j} = {e};" for j, e in enumerate(an)]
    lines += [f"      x{j} = xn{j};" for j in range(nx)]
    lines += [f"      a{j} = an{j};" for j in range(na)]
    lines += ["    }", "    {", "      const vd kk = bc((double)n_steps);"]
    if road:
        lines += ["      const double *tk = T + 3 * (n_steps - 1);"] + ["      " + s for s in final[1]]
    lines += ["      " + s for s in pre_last + body_last]
    lines += [f"      store(R + {j} * stride + g, {e});" for j, e in enumerate(af)]
    lines += ["    }", "  }", "}", ""]
    return "\n".join(lines)

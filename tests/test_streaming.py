"""The sweep kernel's running metric accumulators (susopt.kernels.streaming) and its
vector C code (susopt.kernels.simd), each against an independent evaluation: the numpy
metric definitions on the stored series, and CasADi's VM on the same SX."""

from __future__ import annotations

import ctypes
import re

import casadi as ca
import numpy as np
import pytest

from susopt.kernels import simd
from susopt.kernels.streaming import Streams
from susopt.metrics import forms, registry as metrics
from susopt.metrics.forms import GridContext, StreamSample
from susopt.sim.compile import shared_library


class FakeModel:
    """Only what Streams reads: roles of outputs."""
    roles = {"displacement": ("d1", "d2"), "acceleration": ("acc",), "seat_acceleration": ("seat",),
             "travel": ("tr1", "tr2"), "tire_load_ratio": ("r1",), "force": ("u1",),
             "bump_stop_force": ("b1", "b2"), "tire_force": ("f1", "f2")}


def series(n_designs: int, n_t: int, dt: float, rng):
    """Decaying oscillations around per-design finals, with special designs:
    0 never leaves the band, 1 is still outside at the end, 2 has a NaN
    sample, 3 has an infinite sample; negative stretches for lift-off."""
    t = dt * np.arange(n_t)
    names = list(dict.fromkeys(n for r in FakeModel.roles.values() for n in r))
    final = rng.uniform(-0.05, 0.05, (n_designs, 2))
    amplitude = rng.uniform(0.02, 0.1, (n_designs, 2))
    y = {}
    for j, name in enumerate(names):
        decay = rng.uniform(0.5, 4.0, n_designs)[:, None]
        freq = rng.uniform(0.5, 3.0, n_designs)[:, None]
        v = rng.normal(0, 1, (n_designs, 1)) * np.exp(-decay * t) * np.cos(2 * np.pi * freq * t)
        v = v + 0.01 * rng.normal(size=(n_designs, n_t))
        if name in ("d1", "d2"):
            k = ("d1", "d2").index(name)
            v = final[:, k:k + 1] + amplitude[:, k:k + 1] * v
            v[0] = final[0, k]                                  # inside the band throughout
            v[1, -1] = final[1, k] + 2 * amplitude[1, k]        # outside at the last sample
        v[2, n_t // 2] = np.nan
        v[3, n_t // 3] = np.inf
        y[name] = v
    return t, final, amplitude, y


def keys():
    return [k for k, m in metrics.REGISTRY.items() if m.form != "stationary" and m.role in FakeModel.roles]


def test_every_time_domain_form_is_streamed():
    forms = {metrics.REGISTRY[k].form for k in keys()}
    assert forms == set(metrics.FORMS) - {"stationary"}


def test_accumulators_equal_the_numpy_definitions():
    rng = np.random.default_rng(4)
    dt, n_t, n = 0.01, 400, 12
    t, final, amplitude, y = series(n, n_t, dt, rng)
    band, onset = 0.05, 0.3
    streams = Streams(FakeModel, keys(), dt)
    a, yk, k = ca.SX.sym("a", streams.size), ca.SX.sym("y", len(streams.outputs)), ca.SX.sym("k")
    c = ca.SX.sym("c", streams.n_context)
    fold = ca.Function("fold", [a, yk, k, c], [streams.update(a, yk, k, c)]).map(n)
    C = streams.context(final, amplitude, band)
    R = np.tile(streams.init[:, None], (1, n))
    Y = np.stack([y[name] for name in streams.outputs])  # (outputs, designs, time)
    for i in range(n_t):
        R = np.asarray(fold(R, Y[:, :, i], i, C.T))
    with np.errstate(all="ignore"):
        got = streams.finish(R.T, t, final, amplitude, onset, band)
    roles = {m.role for m in map(metrics.REGISTRY.get, keys())}
    with np.errstate(all="ignore"):
        ref = metrics.evaluate(keys(), {r: np.stack([y[o] for o in FakeModel.roles[r]]) for r in roles}, t,
                               final.T, amplitude.T, onset, band)
    for col, key in enumerate(keys()):
        a_, b_ = got[:, col], np.asarray(ref[key])
        assert np.array_equal(np.isnan(a_), np.isnan(b_)), key
        ok = np.isfinite(b_)
        assert np.array_equal(a_[~ok & ~np.isnan(b_)], b_[~ok & ~np.isnan(b_)]), key  # infinities
        assert np.allclose(a_[ok], b_[ok], rtol=1e-12, atol=1e-15), (key, np.abs(a_[ok] - b_[ok]).max())
    settling = got[:, keys().index("settling_time")]
    assert settling[0] == 0.0 and np.isnan(settling[1]) and np.isnan(settling[2])


OPS = [lambda x, p: ca.fmax(x[0], p[0]), lambda x, p: ca.fmin(x[1], p[0]), lambda x, p: ca.fabs(x[0] - p[1]),
       lambda x, p: ca.if_else(x[0] <= p[0], x[1], -x[1]), lambda x, p: ca.sqrt(ca.fabs(x[1]) + 1),
       lambda x, p: ca.tanh(x[0]), lambda x, p: ca.sign(x[1]) * x[0] ** 2, lambda x, p: x[0] ** p[1],
       lambda x, p: ca.logic_and(x[0] > 0, x[1] < p[0]) + ca.logic_not(x[0] == p[1]),
       lambda x, p: ca.atan2(x[0], p[0]) + ca.exp(-x[1] ** 2) + ca.floor(3 * x[0]),
       lambda x, p: 1.0 / (p[0] + 2.0) * x[1] + 2 * x[0],
       lambda x, p: 1 / (x[1] + 3) + ca.asinh(x[0]) + ca.remainder(x[0], 0.3),
       lambda x, p: ca.sign(p[0]) + ca.sign(p[1] - 1)]  # p0 is NaN and p1 infinite for some designs


def test_vector_c_equals_casadi_vm(c_compiler):
    """A made-up step using every kind of operation simd writes (vector,
    masked and lane-wise), with NaN and infinite inputs: the C loop gives the
    VM's numbers, and invariant instructions are hoisted out of the loop."""
    x, a, w, k, p, c, h = (ca.SX.sym("x", 2), ca.SX.sym("a", len(OPS)), ca.SX.sym("w", 1), ca.SX.sym("k"),
                           ca.SX.sym("p", 2), ca.SX.sym("c", 1), ca.SX.sym("h"))
    values = [op(x, p) for op in OPS]
    x_next = ca.vertcat(x[1] * (1 - h * p[0]) + h * w[0], x[0] + h * ca.sin(x[1]) + c[0] * k * h)
    a_next = ca.vertcat(*[ca.fmax(a[i], v) if i % 2 else a[i] + v for i, v in enumerate(values)])
    step = ca.Function("step", [x, a, w, k, p, c, h], [x_next, a_next])
    wl = ca.SX.sym("w", 1)
    last = ca.Function("last", [x, a, wl, k, p, c, h], [a + k * wl[0]])
    source = simd.loop(step, last, "test_kernel")
    hoisted = source[:source.index("for (long k")]
    assert re.search(r"= (p0 \+ s\d+|s\d+ \+ p0);", hoisted)  # 1 / (p0 + 2), once per vector of designs
    library = shared_library("test_kernel", source)
    fn = ctypes.CDLL(str(library)).test_kernel
    dp = ctypes.POINTER(ctypes.c_double)
    fn.argtypes = [ctypes.c_long] * 4 + [ctypes.c_double] + [dp] * 7
    rng = np.random.default_rng(2)
    n, N, dt = 2 * simd.LANES, 50, 0.01
    P = np.asfortranarray(np.column_stack([rng.uniform(-1, 1, n), rng.uniform(0.5, 2, n)]))
    P[3, 0], P[5, 1] = np.nan, np.inf
    C = np.asfortranarray(rng.uniform(-1, 1, (n, 1)))
    x0, A0 = np.array([0.3, -0.2]), np.zeros(len(OPS))
    W, wN = np.ascontiguousarray(rng.normal(size=(N, 1))), np.array([0.7])
    R = np.empty((n, len(OPS)), order="F")
    fn(0, n, n, N, dt, *[arr.ctypes.data_as(dp) for arr in (x0, W, wN, P, C, A0, R)])
    for i in range(n):
        xi, ai = x0, A0
        for kk in range(N):
            xi, ai = (np.asarray(v).ravel() for v in step(xi, ai, W[kk], kk, P[i], C[i], dt))
        ref = np.asarray(last(xi, ai, wN, N, P[i], C[i], dt)).ravel()
        assert np.array_equal(np.isnan(R[i]), np.isnan(ref)), i
        ok = ~np.isnan(ref)
        assert np.array_equal(R[i][ok], ref[ok]), (i, R[i] - ref)


def test_unsupported_operation_is_refused():
    x = ca.SX.sym("x", 1)
    others = [ca.SX.sym(s, 1) for s in "awkpch"]
    step = ca.Function("s", [x, *others], [x, ca.erfinv(x)])
    with pytest.raises(simd.Unsupported):
        simd.loop(step, ca.Function("l", [x, *others], [others[0]]), "nope")


def test_a_one_sided_peak_is_one_form_object():
    """The shape of a new form: a Peak over a signed transform, max(−y, 0)
    (e.g. the compression side of a travel), streamed sample by sample
    equals its numpy definition, including the floor at 0 for a response
    that never goes negative."""
    form = forms.Peak("one_sided_peak", forms.NEGATIVE)
    rng = np.random.default_rng(5)
    y = rng.normal(size=(6, 250)) + np.array([[0.0], [0.5], [-0.5], [5.0], [0.0], [0.0]])  # row 3 never < 0
    a, yk, k = ca.SX.sym("a", len(form.initial(0.01))), ca.SX.sym("y"), ca.SX.sym("k")
    fold = ca.Function("fold", [a, yk, k], [ca.vertcat(*form.fold([a[0]], yk, StreamSample(k, 0.01)))]).map(6)
    R = np.tile(np.array(form.initial(0.01))[:, None], (1, 6))
    for i in range(y.shape[1]):
        R = np.asarray(fold(R, y[:, i], i))
    grid = GridContext(0.01 * np.arange(250), 0.01, None, None)
    got = form.finish(R.T, np.sum(y * y, axis=1), grid)
    np.testing.assert_array_equal(got, form.values(y, grid))
    assert got[3] == 0.0 and np.all(got[[0, 1, 2, 4, 5]] > 0)

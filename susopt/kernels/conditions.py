"""Operating conditions inside the sweep kernel: every design on its own road.

A sweep over road keys (``road.speed``, ``road.height``, ``road.length``,
``road.gap``, ``road.frequency``, ``road.start``, ``road.roughness``) gives
every design its own road. :class:`DesignRoads` makes the road's fields
per-design inputs of the kernel (the columns of a matrix Q, like the model
parameters P) and writes the C that evaluates the road of each design at the
stage times of every step (``susopt.sim.integrate.stage_times``: t, t + h/2
and the left limit of t + h), by the definitions of ``susopt.excitation.roads``:

- step, bump, three-bump and sine roads in closed form, their operations in
  numpy's order; sine and cosine by :data:`VECTOR_MATH` (within 2 ulp of C's),
  only where a design is inside a bump, past the sine's start or in the
  ISO fade-in;
- ISO 8608 roads by speed scaling of one spatial profile: x = speed·(t − start),
  the cubic Hermite polynomial of ``Iso8608.profile`` on the grid interval of
  x (``Iso8608.grid``; its coefficients tabulated once, in memory, evaluated in
  Horner form: within a few ulp of numpy's form), the fade-in window, and a
  roughness Gd(n0) scaling the profile by sqrt(Gd(n0)/Gd(n0) of the road) (the
  profile is linear in its amplitudes).

Values therefore equal single simulations to rounding (tested at 1e-12; the
step road bit for bit).

How the road enters the model (the rear wheels' delay (a + b)/speed of the
half and full car, which track each wheel runs on) is read from the model's
own ``excitation_samples``, called once on a probe road whose samples are
symbols: the disturbance rows come out as expressions of road samples at
times t − shift(p, speed), translated to C with the step
(:func:`susopt.kernels.simd.statements`).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from . import simd

FIELDS = {
    "step": ("height", "start", "speed"),
    "bump": ("height", "start", "speed", "length", "gap"),
    "three_bump": ("height", "start", "speed", "length", "gap"),
    "sine": ("height", "start", "speed", "frequency"),
    "iso8608": ("speed", "start", "roughness"),
}
"""Road kind -> its per-design fields (the columns of Q), named as the [road] keys."""

_ATTRIBUTE = {"roughness": "gd0"}
"""[road] key -> the excitation dataclass field, where they differ."""

TWO_PI = repr(2 * math.pi)
"""2π as numpy's ``2 * np.pi`` (a C literal of the same double)."""


MAX_PHASE = 1e7
"""Largest argument (rad) of :data:`VECTOR_MATH`'s sine and cosine (2 ulp up to here)."""

PIO2 = (1.570796325802803, 9.920935791635221e-10, 5.170182981794105e-19)
"""π/2 in three parts (the first two of 30 significant bits: j·part is exact for
integers |j| < 2^23), for the Cody–Waite reduction x − j·π/2 of :data:`VECTOR_MATH`."""


def _taylor(first: int, count: int) -> str:
    """Horner form of the Taylor series sum_k (−1)^k z^k / (2k + first − 1)!, k = 1 .. count, times z."""
    terms = [(-1) ** k / math.factorial(2 * k + first - 1) for k in range(1, count + 1)]
    text = f"bc({terms[-1]!r})"
    for c in reversed(terms[:-1]):
        text = f"bc({c!r}) + z * ({text})"
    return text


VECTOR_MATH = (
    "#define RND 6755399441055744.0\n"  # 1.5·2^52: (v + RND) − RND rounds |v| < 2^51 to the nearest integer
    "static inline int any(vi m) { long long r = 0; for (int j = 0; j < L; ++j) r |= m[j]; return r != 0; }\n"
    "static inline int all(vi m) { long long r = -1; for (int j = 0; j < L; ++j) r &= m[j]; return r != 0; }\n"
    "static inline vd vfloor(vd v) { const vd t = (v + bc(RND)) - bc(RND); return pick(t > v, t - ONE, t); }\n"
    "#if defined(__clang__)\n#define SHUF(a, b, i, j, k, l) __builtin_shufflevector(a, b, i, j, k, l)\n"
    "#else\n#define SHUF(a, b, i, j, k, l) __builtin_shuffle(a, b, (vi){i, j, k, l})\n#endif\n"
    "static inline __attribute__((always_inline)) void gather4(const double *base, vi i, vd *c0, vd *c1, vd *c2,"
    " vd *c3) {\n"
    "#if L == 4\n"  # one row of four per lane, transposed in registers
    "  const vd r0 = load(base + 4 * i[0]), r1 = load(base + 4 * i[1]), r2 = load(base + 4 * i[2]),"
    " r3 = load(base + 4 * i[3]);\n"
    "  const vd t0 = SHUF(r0, r1, 0, 4, 2, 6), t1 = SHUF(r0, r1, 1, 5, 3, 7), t2 = SHUF(r2, r3, 0, 4, 2, 6),"
    " t3 = SHUF(r2, r3, 1, 5, 3, 7);\n"
    "  *c0 = SHUF(t0, t2, 0, 1, 4, 5); *c1 = SHUF(t1, t3, 0, 1, 4, 5); *c2 = SHUF(t0, t2, 2, 3, 6, 7);"
    " *c3 = SHUF(t1, t3, 2, 3, 6, 7);\n"
    "#else\n"
    "  for (int j = 0; j < L; ++j) { const double *e = base + 4 * i[j]; (*c0)[j] = e[0]; (*c1)[j] = e[1];"
    " (*c2)[j] = e[2]; (*c3)[j] = e[3]; }\n"
    "#endif\n}\n"
    "static inline __attribute__((always_inline)) void vsincos(vd x, vd *sn, vd *cs) {\n"
    f"  const vd v = x * bc({2 / math.pi!r}) + bc(RND), j = v - bc(RND);\n"
    "  const vi quadrant = (vi)v & 3;\n"
    f"  const vd r = ((x - j * bc({PIO2[0]!r})) - j * bc({PIO2[1]!r})) - j * bc({PIO2[2]!r}), z = r * r;\n"
    f"  const vd s = r + r * z * ({_taylor(2, 8)});\n"
    f"  const vd c = ONE + z * ({_taylor(1, 9)});\n"
    "  const vi odd = (quadrant & 1) != 0, neg_s = (quadrant & 2) != 0, neg_c = ((quadrant + 1) & 2) != 0;\n"
    "  const vd s0 = pick(odd, c, s), c0 = pick(odd, s, c);\n"
    "  *sn = pick(neg_s, -s0, s0); *cs = pick(neg_c, -c0, c0);\n"
    "}\n")
"""Branch-free vector C of the kernel's roads (no calls in the time loop: a call
there spills the state out of the vector registers): ``vfloor``; ``vsincos``, sin
and cos by Cody–Waite reduction to [−π/4, π/4] and Taylor series to z^17 and
z^18 (truncation below 1e-19; within a few ulp of C's ``sin`` and ``cos`` for
|x| < 10^7), ``gather4`` (four consecutive doubles per lane at lane indices,
transposed to four vectors), ``any`` and ``all`` of a lane mask."""


class _Probe:
    """A road whose ``value`` and ``rate`` record their argument (an SX
    expression of t, the parameters and the road's speed) and return a new
    symbol standing for that sample."""

    def __init__(self, speed, track: int, calls: list):
        self.speed, self._track, self._calls = speed, track, calls

    def value(self, t):
        return self._sample(t, "value")

    def rate(self, t):
        return self._sample(t, "rate")

    def _sample(self, t, which: str):
        if isinstance(t, np.ndarray):
            t = t.ravel()[0]
        symbol = ca.SX.sym(f"road_{which}_{len(self._calls)}")
        self._calls.append((self._track, which, ca.SX(t), symbol))
        return np.array([symbol], dtype=object)


class _TrackedProbe(_Probe):
    """The probe of an ISO 8608 road: with ``tracks = "independent"`` the right wheels run on track 1."""

    def __init__(self, speed, calls: list, independent: bool):
        super().__init__(speed, 0, calls)
        self._right = _Probe(speed, 1, calls) if independent else self

    def tracks(self):
        return self, self._right


class DesignRoads:
    """The road ``excitation`` of ``model`` with its fields (:data:`FIELDS`)
    given per design, over a horizon ending at ``t_end`` (s).

    ``rows`` (placeholder samples -> the model's disturbance w) and
    ``arguments`` ((t, p, q) -> the time argument of every distinct road
    point) come from the model's ``excitation_samples`` on a probe road;
    ``points[i]`` is the track of point i, ``samples[j]`` = (point, "value" or
    "rate") the placeholder j. ``data`` holds the ISO 8608 tables (the
    profile's polynomial coefficients on each track used; one unused double
    for the closed-form roads).
    """

    def __init__(self, model, excitation, t_end: float = np.inf):
        kind = excitation.kind
        if kind not in FIELDS:
            raise ValueError(f"the {kind} excitation has no per-design form")
        self.model, self.excitation, self.kind, self.fields = model, excitation, kind, FIELDS[kind]
        self.t_end = float(t_end)
        q, t, calls = ca.SX.sym("q", len(self.fields)), ca.SX.sym("t"), []
        speed = q[self.fields.index("speed")]
        probe = (_TrackedProbe(speed, calls, excitation.tracks_mode == "independent") if kind == "iso8608"
                 else _Probe(speed, 0, calls))
        values = {name: model.p[i] for i, name in enumerate(model.param_names)}
        rows = np.asarray(model.excitation_samples(probe, t, values), dtype=object).reshape(-1)
        points, where = [], {}
        self.samples = []
        for track, which, argument, _ in calls:
            key = (track, str(argument))
            if key not in where:
                where[key] = len(points)
                points.append((track, argument))
            self.samples.append((where[key], which))
        self.rows = ca.Function("road_rows", [ca.vertcat(*[c[3] for c in calls])],
                                [ca.vertcat(*[ca.SX(r) for r in rows])])
        self.arguments = ca.Function("road_arguments", [t, model.p, q], [ca.vertcat(*[a for _, a in points])])
        self.points = [track for track, _ in points]
        self.data = self._grids() if kind == "iso8608" else np.zeros(1)

    @property
    def n_samples(self) -> int:
        """Road samples (placeholders) per stage time."""
        return len(self.samples)

    @property
    def signature(self) -> tuple:
        """What the generated C depends on (kernels of equal signatures are interchangeable)."""
        exc = self.excitation
        constants = (exc.count,) if self.kind in ("bump", "three_bump") else ()
        if self.kind == "iso8608":
            dx = self.excitation.grid()[0]
            constants = (exc.distance, dx, self._grid_size, exc.fade_in, exc.roughness)
        return self.kind, tuple(self.points), tuple(self.samples), constants

    # -- per-design values -------------------------------------------------------------------
    def values(self, n: int, names=(), columns=None) -> np.ndarray:
        """Q (n × fields): the road's fields, the keys ``names`` (``speed``, ...)
        set to the columns of ``columns`` (n × len(names))."""
        Q = np.tile([float(self._base(f)) for f in self.fields], (n, 1))
        for i, name in enumerate(names):
            Q[:, self.fields.index(name)] = columns[:, i]
        if self.kind == "sine":
            phase = 2 * np.pi * np.abs(self.column(Q, "frequency") * (self.t_end - self.column(Q, "start")))
            if len(Q) and phase.max() >= MAX_PHASE:
                raise ValueError(f"the sine road reaches a phase of {phase.max():.3g} rad within the horizon; the "
                                 f"sweep kernel's sine is accurate to {MAX_PHASE:.0e} rad (frequency × horizon "
                                 f"< {MAX_PHASE / (2 * np.pi):.3g} cycles)")
        return Q

    def _base(self, field: str) -> float:
        if field == "roughness":
            return self.excitation.roughness
        return getattr(self.excitation, field)

    def column(self, Q: np.ndarray, field: str) -> np.ndarray:
        return Q[:, self.fields.index(field)]

    def scale(self, Q: np.ndarray) -> np.ndarray:
        """ISO 8608: each design's profile scale sqrt(Gd(n0) / Gd(n0) of the config's road)."""
        return np.sqrt(self.column(Q, "roughness") / self.excitation.roughness)

    def onset(self, Q: np.ndarray) -> np.ndarray:
        """Each design's excitation onset (s): its start."""
        return self.column(Q, "start")

    def final(self, Q: np.ndarray) -> np.ndarray:
        """Each design's final road value (m): the step height, else 0."""
        return self.column(Q, "height") if self.kind == "step" else np.zeros(len(Q))

    def height(self, Q: np.ndarray) -> np.ndarray:
        """Each design's height (m): the bump, step or sine height; the ISO road's RMS."""
        if self.kind == "iso8608":
            return self.excitation.height * self.scale(Q)
        return self.column(Q, "height")

    def excitation_of(self, q) -> object:
        """The ``susopt.excitation.roads`` object of one design's fields ``q``."""
        return dataclasses.replace(self.excitation, **{_ATTRIBUTE.get(f, f): float(v) for f, v in zip(self.fields, q)})

    # -- ISO 8608 grids ------------------------------------------------------------------------
    @property
    def _grid_size(self) -> int:
        return self.excitation.grid()[1].size

    def _grids(self) -> np.ndarray:
        """Track 0 (and track 1 when a wheel runs on it): per grid interval i
        the coefficients c0 .. c3 of ``Iso8608.profile``'s cubic Hermite
        polynomial h = ((c3 s + c2) s + c1) s + c0 in s = x/dx − i ∈ [0, 1)."""
        left, right = self.excitation.tracks()
        tables = []
        for track in [left] + ([right] if 1 in self.points else []):
            dx, y0, slope = track.grid()
            y1, m0 = np.roll(y0, -1), slope * dx
            m1 = np.roll(m0, -1)
            tables.append(np.column_stack([y0, m0, 3 * (y1 - y0) - 2 * m0 - m1, 2 * (y0 - y1) + m0 + m1]).ravel())
        return np.ascontiguousarray(np.concatenate(tables), dtype=float)

    # -- C -----------------------------------------------------------------------------------
    def c_prelude(self) -> str:
        """Helper C after simd's prelude (``vd``, ``vi``, ``pick``, ``ZERO``, ``L``)."""
        text = VECTOR_MATH
        if self.kind == "iso8608":
            exc = self.excitation
            text += (f"#define DIST {float(exc.distance)!r}\n#define DX {exc.grid()[0]!r}\n"
                     f"#define NG {self._grid_size}L\n#define BASE {exc.roughness!r}\n")
        return text

    def c_group(self) -> list[str]:
        """Statements per group of designs: the fields q{j} (loaded from Q) and
        the road's per-design constants (hoisted out of the time loop)."""
        lines = [f"const vd q{j} = load(Q + {j} * stride + g);" for j in range(len(self.fields))]
        q = {f: f"q{j}" for j, f in enumerate(self.fields)}
        if self.kind in ("bump", "three_bump"):  # Bump: duration, starts, 0.5 height and 0.5 height omega
            lines += ["const vd rg_hh = bc(0.5) * {height};".format(**q),
                      "const vd rg_hr = rg_hh * ((bc({0}) * {speed}) / {length});".format(TWO_PI, **q),
                      "const vd rg_dur = {length} / {speed};".format(**q)]
            for i in range(self.excitation.count):
                lines += [(f"const vd rg_t0_{i} = {q['start']} + (bc({float(i)!r}) * ({q['length']} + {q['gap']}))"
                          f" / {q['speed']};"), f"const vd rg_te_{i} = rg_t0_{i} + rg_dur;"]
        elif self.kind == "sine":  # Sine: w = 2π frequency and height w
            lines += ["const vd rg_w = bc({0}) * {frequency};".format(TWO_PI, **q),
                      "const vd rg_hw = {height} * rg_w;".format(**q)]
        elif self.kind == "iso8608":
            lines += self._c_iso_group(q)
        return lines

    def _c_iso_group(self, q) -> list[str]:
        """ISO 8608 per group: the profile scale, whether a design's x passes
        the profile's period (x grows with t: then at the end) and, per road
        point, the time after which no design is inside its fade-in (the
        latest start + fade_in/speed + the point's delay, plus 1 ns)."""
        lines = ["vd rg_scale; for (int j = 0; j < L; ++j) rg_scale[j] = sqrt({roughness}[j] / BASE);".format(**q),
                 "const vd rg_dscale = rg_scale / bc(DX);",
                 "const int rg_wrap = !all({speed} * (bc(T[3 * n_steps - 1]) - {start}) < bc(DIST));".format(**q)]
        lines += [f"const double *CF{t} = D + {4 * i} * NG;" for i, t in enumerate(sorted(set(self.points)))]
        pre, _, (at_zero,) = simd.statements(self.arguments, {0: lambda j: "ZERO", 1: lambda j: f"p{j}",
                                                              2: lambda j: f"q{j}"}, set(), "rz_")
        lines += pre
        for i, expr in enumerate(at_zero):  # the argument at t = 0 is minus the point's delay
            lines.append(f"double rg_fade{i} = -INFINITY; {{ const vd e = {q['start']} + "
                         f"bc({float(self.excitation.fade_in)!r}) / {q['speed']} - ({expr}); "
                         f"for (int j = 0; j < L; ++j) if (!(e[j] <= rg_fade{i})) rg_fade{i} = e[j]; }} "
                         f"rg_fade{i} += 1e-9;")
        return lines

    def c_stage(self, time: str, tag: str) -> tuple[list[str], list[str], list[str]]:
        """(invariant statements, statements, sample names) of the road at the
        stage time ``time`` (a C double expression): the C names of the
        placeholders, in :attr:`samples` order."""
        pre, body, (args,) = simd.statements(self.arguments, {0: lambda j: f"bc({time})", 1: lambda j: f"p{j}",
                                                              2: lambda j: f"q{j}"}, {0}, f"ra{tag}_")
        q = {f: f"q{j}" for j, f in enumerate(self.fields)}
        write = getattr(self, f"_c_{'bump' if self.kind == 'three_bump' else self.kind}")
        for i, track in enumerate(self.points):
            point = _Point(f"rt{tag}_{i}", f"rv{tag}_{i}", f"rr{tag}_{i}", f"{tag}_{i}", q, track, i, time)
            body.append(f"const vd {point.tau} = {args[i]};")
            body += write(point)
        names = [f"{'rv' if which == 'value' else 'rr'}{tag}_{point}" for point, which in self.samples]
        return pre, body, names

    @staticmethod
    def _c_step(p) -> list[str]:
        # Step.value: np.where(t >= start, height, 0.0); its rate is 0
        return [f"const vd {p.value} = pick({p.tau} >= {p.q['start']}, {p.q['height']}, ZERO);",
                f"const vd {p.rate} = ZERO;"]

    def _c_bump(self, p) -> list[str]:
        # Bump._phase, value and rate: 2π (t − t0)/duration inside each bump (the later bump wins),
        # 0.5 height (1 − cos phase) and 0.5 height omega sin phase there, 0 outside
        tau, tag = p.tau, p.tag
        lines = [f"vd ph{tag} = ZERO; vi in{tag} = (vi)ZERO;"]
        for i in range(self.excitation.count):
            lines.append(f"{{ const vi m = ({tau} >= rg_t0_{i}) & ({tau} <= rg_te_{i}); if (any(m)) {{ "
                         f"ph{tag} = pick(m, (bc({TWO_PI}) * ({tau} - rg_t0_{i})) / rg_dur, ph{tag}); "
                         f"in{tag} |= m; }} }}")
        lines += [f"vd {p.value} = ZERO, {p.rate} = ZERO;",
                  (f"if (any(in{tag})) {{ vd sn, cs; vsincos(ph{tag}, &sn, &cs); "
                  f"{p.value} = pick(in{tag}, rg_hh * (ONE - cs), ZERO); "
                  f"{p.rate} = pick(in{tag}, rg_hr * sn, ZERO); }}")]
        return lines

    @staticmethod
    def _c_sine(p) -> list[str]:
        # Sine.value and rate: height sin(w (t − start)), height w cos(w (t − start)) from the start on
        start, tag = p.q["start"], p.tag
        return [f"const vi m{tag} = {p.tau} >= {start};", f"vd {p.value} = ZERO, {p.rate} = ZERO;",
                (f"if (any(m{tag})) {{ vd sn, cs; vsincos(rg_w * ({p.tau} - {start}), &sn, &cs); "
                f"{p.value} = pick(m{tag}, {p.q['height']} * sn, ZERO); {p.rate} = pick(m{tag}, rg_hw * cs, ZERO); }}")]

    def _c_iso8608(self, p) -> list[str]:
        # Iso8608._signal, profile and _window: x = speed (t − start), the cubic Hermite polynomial
        # of the grid interval of max(x, 0) mod distance, the raised-cosine fade-in over fade_in
        # (after every design's fade-in the window is 1 and its slope 0: h and speed·dh)
        fade, tag, q = float(self.excitation.fade_in), p.tag, p.q
        x, s, fl, i, u = f"x{tag}", f"s{tag}", f"fl{tag}", f"i{tag}", f"u{tag}"
        h, dh, c = f"h{tag}", f"dh{tag}", [f"c{k}{tag}" for k in range(4)]
        top = "bc((double)(NG - 1))"
        lines = [f"const vd {x} = {q['speed']} * ({p.tau} - {q['start']});",
                 f"vd {s} = pick({x} > ZERO, {x}, ZERO);",
                 f"if (rg_wrap) {s} = pick({s} < bc(DIST), {s}, {s} - vfloor({s} / bc(DIST)) * bc(DIST));",
                 f"{s} = {s} / bc(DX);",
                 f"const vd {fl} = pick(vfloor({s}) < {top}, vfloor({s}), {top});",  # NaN: the last interval
                 f"{s} = {s} - {fl};",
                 f"const vi {i} = (vi)({fl} + bc(RND)) - (vi)bc(RND);",
                 f"vd {', '.join(c)}; gather4(CF{p.track}, {i}, &{c[0]}, &{c[1]}, &{c[2]}, &{c[3]});",
                 f"const vd {u} = {s} * {c[3]};",
                 f"const vd {h} = rg_scale * ({c[0]} + {s} * ({c[1]} + {s} * ({c[2]} + {u})));",
                 f"const vd {dh} = rg_dscale * ({c[1]} + {s} * (bc(2.0) * {c[2]} + bc(3.0) * {u}));",
                 f"vd {p.value} = {h}, {p.rate} = {q['speed']} * {dh};",
                 f"if ({p.time} < rg_fade{p.index}) {{"]
        if fade > 0:
            end = 0.5 * (1 - float(np.cos(np.pi)))  # the window after the fade-in, as numpy gives it
            lines += [f"  vd r = pick({x} >= bc({fade!r}), bc({end!r}), ZERO), dr = ZERO;",
                      f"  const vi in = ({x} > ZERO) & ({x} < bc({fade!r}));",
                      (f"  if (any(in)) {{ vd sn, cs; vsincos(bc({math.pi!r}) * ({x} / bc({fade!r})), &sn, &cs); "
                      f"r = pick(in, bc(0.5) * (ONE - cs), r); dr = pick(in, bc({0.5 * math.pi / fade!r}) * sn, dr); }}")]
        else:
            lines.append(f"  const vd r = pick({x} >= ZERO, ONE, ZERO), dr = ZERO;")
        lines += [f"  {p.value} = {h} * r; {p.rate} = {q['speed']} * ({dh} * r + {h} * dr);", "}"]
        return lines


@dataclasses.dataclass(frozen=True)
class _Point:
    """The C names of one road point at one stage: its time argument ``tau``,
    the value and rate it defines, a unique ``tag``, the fields ``q``, its
    track, its index among the road's points and the stage time (a C double)."""

    tau: str
    value: str
    rate: str
    tag: str
    q: dict
    track: int
    index: int
    time: str

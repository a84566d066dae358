"""An independent reference for the nonlinear vehicle models: Newton–Euler
equations in numpy (tables by ``np.interp`` with end-slope extension), the
static equilibrium by ``scipy.optimize.root`` and the trajectory by SciPy
``solve_ivp`` (DOP853, tight tolerances) restarted at the road's breakpoints
and at every kink of the force elements (table points, damper zero and knee
velocities, tyre lift-off), located as events.

It shares no code with ``susopt.models``: only the parameter values.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

G = 9.81


def table(x, xs, ys, floor=False):
    """Piecewise-linear ys(xs) at x, extended by the end slopes (``floor``:
    zero before the first point)."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    if floor and x < xs[0]:
        return 0.0
    if x < xs[0]:
        return ys[0] + (ys[1] - ys[0]) / (xs[1] - xs[0]) * (x - xs[0])
    if x > xs[-1]:
        return ys[-1] + (ys[-1] - ys[-2]) / (xs[-1] - xs[-2]) * (x - xs[-1])
    return float(np.interp(x, xs, ys))


class Corner:
    """One corner: position (x ahead, y left, m), unsprung mass, tyre, and
    force-element callables of compression c (m) and extension rate v (m/s)."""

    def __init__(self, x, y, mu, kt, spring, damper, bump=None, rebound=None, lift_off=False,
                 kinks_c=(), kinks_v=()):
        self.x, self.y, self.mu, self.kt = x, y, mu, kt
        self.spring, self.damper, self.bump, self.rebound = spring, damper, bump, rebound
        self.lift_off, self.kinks_c, self.kinks_v = lift_off, tuple(kinks_c), tuple(kinks_v)

    def static_force(self, c):
        f = self.spring(c)
        if self.bump:
            f += self.bump(c)
        if self.rebound:
            f -= self.rebound(-c)
        return f


class Vehicle:
    """Body with heave (+ pitch, + roll) over corners; optional seat
    (mass, k, c, x, y) and anti-roll bars {(left, right): (k_roll, track)}."""

    def __init__(self, mass, corners, pitch_inertia=None, roll_inertia=None, seat=None, arb=None):
        self.m, self.corners = mass, corners
        self.inertia = [i for i in (pitch_inertia, roll_inertia) if i is not None]
        self.nb = 1 + len(self.inertia)
        self.seat, self.arb = seat, arb or {}
        self.n = self.nb + len(corners) + (1 if seat else 0)

    def point(self, q, x, y):
        z = q[0]
        if self.nb > 1:
            z -= x * q[1]
        if self.nb > 2:
            z += y * q[2]
        return z

    def masses(self):
        m = [self.m, *self.inertia, *[c.mu for c in self.corners]]
        return np.array(m + ([self.seat[0]] if self.seat else []))

    def forces(self, q, v, road):
        """Generalised forces (gravity, elements, tyres) at absolute q, v."""
        nb, Q = self.nb, np.zeros(self.n)
        Q[0] -= self.m * G
        comp = [q[nb + i] - self.point(q, c.x, c.y) for i, c in enumerate(self.corners)]
        rate = [v[nb + i] - self.point(v, c.x, c.y) for i, c in enumerate(self.corners)]
        F = [c.static_force(comp[i]) - c.damper(-rate[i]) for i, c in enumerate(self.corners)]
        for (l, r), (k, t) in self.arb.items():
            f = k / t ** 2 * (comp[l] - comp[r])
            F[l] += f
            F[r] -= f
        for i, c in enumerate(self.corners):
            lever = [1.0, -c.x, c.y][:nb]
            Q[:nb] += F[i] * np.array(lever)
            tire = c.kt * (road[2 * i] - q[nb + i])
            if c.lift_off:
                tire = max(tire, 0.0)
            Q[nb + i] += -F[i] + tire - c.mu * G
        if self.seat:
            ms, ks, cs, sx, sy = self.seat
            S = ks * (self.point(q, sx, sy) - q[-1]) + cs * (self.point(v, sx, sy) - v[-1])
            Q[-1] += S - ms * G
            Q[:nb] -= S * np.array([1.0, -sx, sy][:nb])
        return Q

    def equilibrium(self):
        guess = np.full(self.n, -0.02)
        guess[1:self.nb] = 0.0
        sol = root(lambda q: self.forces(q, np.zeros(self.n), np.zeros(2 * len(self.corners))), guess,
                   method="lm", tol=1e-15)
        assert sol.success, sol.message
        return sol.x

    def kinks(self, q, v, road):
        """Functions whose zeros are the kinks of the right-hand side."""
        out = []
        nb = self.nb
        for i, c in enumerate(self.corners):
            comp = q[nb + i] - self.point(q, c.x, c.y)
            rate = v[nb + i] - self.point(v, c.x, c.y)
            out += [comp - k for k in c.kinks_c] + [-rate - k for k in c.kinks_v]
            if c.lift_off:
                out.append(c.kt * (road[2 * i] - q[nb + i]))
        return out

    def simulate(self, road, t, breakpoints=(), rtol=1e-12):
        """Absolute positions q(t) (n × len(t)) from the static equilibrium at
        rest; ``road(t)`` returns [z_r, ż_r] per corner (flattened)."""
        qs = self.equilibrium()
        mass = self.masses()
        n = self.n

        def rhs(time, s):
            return np.concatenate([s[n:], self.forces(s[:n], s[n:], road(time)) / mass])

        def event(j):
            f = lambda time, s: self.kinks(s[:n], s[n:], road(time))[j]  # noqa: E731
            f.terminal = True
            return f

        state, t0, out = np.concatenate([qs, np.zeros(n)]), 0.0, []
        stops = sorted({b for b in breakpoints if 0 < b < t[-1]} | {t[-1]})
        sample = []
        for stop in stops:
            while t0 < stop:
                # a short event-free step off a kink, then integrate to the next kink
                skip = min(1e-9, stop - t0)
                sol = solve_ivp(rhs, (t0, t0 + skip), state, method="DOP853", rtol=rtol, atol=1e-15,
                                dense_output=True)
                sample.append((t0, t0 + skip, sol.sol))
                t0, state = t0 + skip, sol.y[:, -1]
                if t0 >= stop:
                    break
                # kinks sitting exactly on zero (a system at rest) are not events
                live = np.nonzero(self.kinks(state[:n], state[n:], road(t0)))[0]
                sol = solve_ivp(rhs, (t0, stop), state, method="DOP853", rtol=rtol, atol=1e-15,
                                events=[event(j) for j in live], dense_output=True)
                end = sol.t[-1]
                sample.append((t0, end, sol.sol))
                t0, state = end, sol.y[:, -1]
        for a, b, f in sample:
            sel = (t >= a) & (t <= b)
            if sel.any():
                out.append((np.flatnonzero(sel), f(t[sel])))
        Y = np.empty((2 * n, len(t)))
        for idx, vals in out:
            Y[:, idx] = vals
        return Y, qs

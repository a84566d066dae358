"""One kinematics derivation for both vehicle builders: the Lagrangian linear
half and full car and the nonlinear corner models give the same kinematic
outputs, equal to the small-angle formulas written out here, and (with linear
elements) the same dynamics about the static equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

from susopt.models import build, suspension
from susopt.models.elements import Group

POSITIONS = {"front_left": ("front", 1), "front_right": ("front", -1), "rear_left": ("rear", 1),
             "rear_right": ("rear", -1), "front": ("front", 0), "rear": ("rear", 0)}


def _expected(values, P, corners, seat):
    """Body point z − x θ + y φ, travel (point − wheel), tyre deflection (wheel − road)."""
    z, theta, phi = values["body_displacement"], values["pitch"], values.get("roll", 0.0)
    out = {}
    for i, c in enumerate(corners):
        axle, side = POSITIONS[c]
        x = P["front_axle_distance"] if axle == "front" else -P["rear_axle_distance"]
        y = side * 0.5 * P[f"{axle}_track"] if side else 0.0
        point = z - x * theta + y * phi
        out[f"body_displacement_{c}"] = point
        out[f"suspension_travel_{c}"] = point - values[f"wheel_displacement_{c}"]
        out[f"tire_deflection_{c}"] = values[f"wheel_displacement_{c}"] - values[f"road_{c}"]
    if seat:
        out["seat_travel"] = values["seat_displacement"] - (z - P["seat_x"] * theta + P["seat_y"] * phi)
    return out


@pytest.mark.parametrize("kind, options", [("half_car", {}), ("full_car", {}), ("full_car", {"seat": False})])
def test_both_builders_share_the_kinematics_and_the_linear_dynamics(kind, options):
    lagrangian = build(kind, **options)
    corners_model = suspension.build(kind, [Group("front"), Group("rear")], **options)
    assert corners_model.states == lagrangian.states and corners_model.nonlinear
    values = {"front_anti_roll_stiffness": 30000.0, "rear_anti_roll_stiffness": 8000.0} if kind == "full_car" else {}
    p_lin, p_nl = lagrangian.param_vector(values), corners_model.param_vector(values)
    P = lagrangian.param_dict(values)
    rng = np.random.default_rng(5)
    corners = [n.removeprefix("force_") for n in lagrangian.inputs]
    for _ in range(4):
        x = rng.normal(size=lagrangian.x.numel()) * 0.02
        u = rng.normal(size=lagrangian.u.numel()) * 200.0
        w = rng.normal(size=lagrangian.w.numel()) * 0.02
        named = dict(zip(lagrangian.states, x)) | dict(zip(lagrangian.disturbances, w))
        expected = _expected(named, P, corners, "seat_mass" in P)
        for model, p in ((lagrangian, p_lin), (corners_model, p_nl)):
            y = dict(zip(model.output_names, np.array(model.h(x, u, w, p)).ravel()))
            for name, value in expected.items():
                assert y[name] == pytest.approx(value, rel=1e-14, abs=1e-16), (model.kind, name)
        f_lin = np.array(lagrangian.f(x, u, w, p_lin)).ravel()
        f_nl = np.array(corners_model.f(x, u, w, p_nl)).ravel()
        np.testing.assert_allclose(f_nl, f_lin, rtol=1e-9, atol=1e-9 * np.abs(f_lin).max())

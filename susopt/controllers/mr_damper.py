"""Magnetorheological (MR) damper: Bingham model and a skyhook current law.

The damper is the Bingham model of :mod:`susopt.models.dampers` (Stanway et
al. 1987, reviewed in Spencer, Dyke, Sain & Carlson 1997, ASCE J. Eng. Mech.
123(3)), whose force F_d (N) is positive resisting extension at the stroke
velocity v (m/s, extension positive: body minus wheel velocity). As an
:class:`~susopt.controllers.base.Actuator` it returns the force on the body,
positive pushing the body up, −F_d:

    F = −(c0_a + c0_b · i) · v − (fc_a + fc_b · i) · tanh(v / v_ref)

i is the coil current (A) in [0, i_max]. Both terms oppose v, so F · v <= 0
always: the damper only dissipates. The accumulator offset f0 of the Bingham
model is a static preload, absorbed in the static equilibrium. The coil current
follows the command with a first-order lag of rate ``eta`` (1/s), discretised
exactly at the controller sample time: i_{k+1} = i_k + (1 − e^{−η T}) (i_cmd − i_k).

Default values are an illustrative passenger-car damper (off state
c0_a = 400 N s/m, fc_a = 40 N; at 2 A: 2000 N s/m and 1040 N yield force), not
identified on a specific device; eta = 190 1/s is Spencer et al.'s current
filter rate.

The controller asks for the continuous skyhook force F_d = −c_sky v_s (or the
hybrid law of :mod:`susopt.controllers.skyhook`) and inverts the model at the
measured stroke velocity (:func:`susopt.models.dampers.bingham_coil`):
i = (|F_d| − c0_a|v| − fc_a tanh(|v|/v_ref)) / (c0_b |v| + fc_b tanh(|v|/v_ref))
clipped to [0, i_max] where F_d · v < 0, else i = 0.

A damper identified by ``susopt identify`` (:mod:`susopt.jobs.identify`) is
read from the ``[damper]`` table of its params.toml (:func:`identified_damper`,
keys :data:`susopt.models.dampers.DAMPER_KEYS`); the controller then says
which model it uses (``identified``: e.g. "the Bingham equivalent of the
identified Spencer model, RMSE 168.0 N against it on the fit record", with
the file), in a notice when it is built and in ``susopt control``'s summary,
which also says when that damper makes the car worse than the passive one.
"""

from __future__ import annotations

import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..config.schema import Key, fraction, nonnegative, positive
from ..errors import ConfigError, SusoptWarning, printable
from ..models.dampers import DAMPER_KEYS, bingham_coil, bingham_force, coil_after
from .base import Actuator, Controller
from .kinds import REPLACES, register, replaces


@dataclass(frozen=True)
class MRDamper(Actuator):
    """Bingham MR damper; command = coil current (A), clipped to [0, i_max]."""

    c0_a: float = 400.0    # N s/m, viscous coefficient at 0 A
    c0_b: float = 800.0    # N s/(m A), viscous coefficient per A
    fc_a: float = 40.0     # N, yield force at 0 A
    fc_b: float = 500.0    # N/A, yield force per A
    i_max: float = 2.0     # A
    v_ref: float = 0.01    # m/s, velocity scale of the smoothed Coulomb term
    semi_active = True
    command_unit = "A"

    def force(self, command, velocity):
        """Force on the body (N, positive up) at the stroke velocity (m/s,
        extension positive) for the coil current ``command`` (A, clipped)."""
        i = ca.fmin(ca.fmax(command, 0.0), self.i_max)
        return -bingham_force(velocity, i, self.c0_a, self.c0_b, self.fc_a, self.fc_b, self.v_ref)


class MRSkyhook(Controller):
    """Hybrid sky/groundhook force request realised by an MR damper.

    ``sky_gain``, ``ground_gain`` (N s/m), ``alpha`` as in the hybrid law;
    ``eta`` (1/s) the current lag rate; the damper parameters as
    :class:`MRDamper`. The MR damper replaces the passive damper(s).
    """

    kind = "mr_damper"

    def __init__(self, name=None, dt=0.001, sky_gain=3000.0, ground_gain=0.0, alpha=1.0, eta=190.0,
                 damper: MRDamper | None = None, replaces=(), identified: str | None = None):
        super().__init__(name, dt, damper or MRDamper(), replaces=replaces)
        self.sky_gain, self.ground_gain, self.alpha, self.eta = map(float, (sky_gain, ground_gain, alpha, eta))
        self.identified = identified
        """The damper model used when it comes from an identification (what it
        is, its fit error, the file), else None."""

    @property
    def n_state(self):
        return self.plant.n_u if self.plant is not None else 0

    def parameters(self):
        return {"sky_gain": np.array([self.sky_gain]), "ground_gain": np.array([self.ground_gain]),
                "alpha": np.array([self.alpha])}

    def bind(self, plant):
        super().bind(plant)
        d = self.actuator
        xc, x, w, theta = self.symbols()
        vs, vu = self.at_state(plant.body_velocity, x), self.at_state(plant.wheel_velocity, x)
        v = vs - vu
        desired = theta[2] * (-theta[0] * vs) + (1 - theta[2]) * (theta[1] * vu)
        i = bingham_coil(desired, v, d.c0_a, d.c0_b, d.fc_a, d.fc_b, d.v_ref)
        i_cmd = ca.if_else(desired * v < 0, ca.fmin(ca.fmax(i, 0.0), d.i_max), 0.0)
        i_next = coil_after(xc, i_cmd, self.eta, self.dt)
        self._law = ca.Function("mr_damper", [xc, x, w, theta], [i_next, i_next], ["xc", "x", "w", "theta"],
                                ["command", "xc_next"])


_DAMPER = {"c0_a": ("N s/m", "viscous coefficient at 0 A"), "c0_b": ("N s/(m A)", "viscous coefficient per A"),
           "fc_a": ("N", "yield force at 0 A"), "fc_b": ("N/A", "yield force per A"),
           "i_max": ("A", "largest coil current"), "v_ref": ("m/s", "velocity scale of the smoothed Coulomb term")}


def identified_damper(table) -> tuple[dict, str]:
    """(damper keys, what the damper is) of the params.toml named by
    ``table``'s ``params`` key (path relative to the config file), for
    :class:`MRDamper`: the keys of its ``[damper]`` table, and its
    ``source`` (the model of the fit and its error) with the file's name."""
    name = table.get("params", kind="str")
    path = Path(table.file).parent / name
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise table.error("params", f"no such file {str(path)!r}") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise table.error("params", f"cannot read {str(path)!r}: {exc}") from None
    damper = data.get("damper")
    if not isinstance(damper, dict):
        raise table.error("params", f"{path.name} has no [damper] table (written by `susopt identify` "
                          "for the mr_damper and bingham models)")
    out = {}
    for key in DAMPER_KEYS:
        value = damper.get(key)
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value) or value < 0:
            raise ConfigError(path, f"damper.{key}", f"must be a finite number >= 0, got {value!r}")
        out[key] = float(value)
    source = damper.get("source")
    what = printable(source) if isinstance(source, str) else "an identified damper"
    return out, f"{what} ({path})"


def _build(name, values, table, context):
    identified = None
    if values.get("params"):  # a damper identified by `susopt identify`: its params.toml
        keys, identified = identified_damper(table)
        values = {**values, **{k: v for k, v in keys.items() if k not in table}}
        warnings.warn(f"controllers.{name}: the damper is {identified}; its command is the coil input of the "
                      "record", SusoptWarning, stacklevel=2)
    damper = MRDamper(**{k: values[k] for k in _DAMPER})
    return MRSkyhook(name, values["dt"], sky_gain=values["sky_gain"], ground_gain=values["ground_gain"],
                     alpha=values["alpha"], eta=values["eta"], damper=damper,
                     replaces=replaces(table, values, context), identified=identified)


register("mr_damper", "MR damper (Bingham model) driven by a hybrid sky/groundhook force request", 0.001,
         _build,
         Key("sky_gain", "float", 3000.0, "N s/m", "skyhook gain of the force request", check=nonnegative),
         Key("ground_gain", "float", 0.0, "N s/m", "groundhook gain of the force request", check=nonnegative),
         Key("alpha", "float", 1.0, "-", "share of the skyhook law", check=fraction),
         Key("eta", "float", 190.0, "1/s", "rate of the coil current lag", check=positive),
         *(Key(k, "float", getattr(MRDamper, k), unit, doc, check=nonnegative if k.endswith("_a") else positive)
           for k, (unit, doc) in _DAMPER.items()),
         Key("params", "str", None, doc="params.toml of `susopt identify`: its [damper] table sets the "
             "damper keys and eta not given here"),
         REPLACES,
         tunable={"sky_gain": ("sky_gain", "N s/m"), "ground_gain": ("ground_gain", "N s/m"),
                  "alpha": ("alpha", "-")})

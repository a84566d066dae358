"""The ``[model]`` table: the model kind, its parameters, initial state and force elements.

Declared here: ``[model]``, ``[model.initial]`` (per model kind),
``[model.params]`` (per model kind, generated from the models' :class:`Param`
declarations and the parameters the force elements add), and the element
tables ``[model.spring]``, ``[model.damper]``, ``[model.bump_stop]``,
``[model.rebound_stop]`` (``front_``/``rear_`` on the half and full car) and
``[model.tire]``. :func:`read` builds the model (:mod:`susopt.models.elements`
holds the element physics) and returns it with its parameter values.
"""

from __future__ import annotations

import numpy as np

from ..models import REGISTRY, Model, Param, build, elements, suspension
from .schema import REQUIRED, SCHEMAS, Derived, Key, Table, positive, register

VEHICLES = ("quarter_car", "half_car", "full_car")
"""Model kinds that take force elements."""

ROLES = ("spring", "damper", "bump_stop", "rebound_stop")
"""Force element tables of a corner group."""

KINDS = {"spring": ("linear", "table"), "damper": ("linear", "asymmetric", "table"),
         "bump_stop": ("table",), "rebound_stop": ("table",)}
"""Kinds of each element (``linear``: the model's own parameter); the first is the default."""

AXIS = {"spring": "compression", "damper": "velocity", "bump_stop": "compression", "rebound_stop": "extension"}
"""The abscissa key of each element's table."""

AXIS_UNIT = {"compression": "m", "velocity": "m/s", "extension": "m"}

SHAPES = {"spring": "the force (compressive) increases strictly with compression",
          "damper": "the force (positive in rebound, resisting extension) does not decrease with the velocity "
                    "(the extension rate) and is 0 at 0",
          "bump_stop": "the force is 0 at the first point and does not decrease",
          "rebound_stop": "the force is 0 at the first point and does not decrease"}
"""What each element's table must be (checked on reading)."""

ASYMMETRIC = (("rebound", "N s/m", "damper slope in rebound below the knee"),
              ("compression", "N s/m", "damper slope in compression below the knee"),
              ("knee_velocity", "m/s", "knee (blow-off) velocity of the digressive damper"),
              ("rebound_high", "N s/m", "damper slope in rebound above the knee"),
              ("compression_high", "N s/m", "damper slope in compression above the knee"))
"""Keys of ``kind = "asymmetric"``: name, unit, description (the knee keys are optional together)."""
KNEE = ("knee_velocity", "rebound_high", "compression_high")

TABLE_PARAMS = {
    "damper": (("rebound_scale", 1.0, "–", "scale of the damper force in rebound", "positive"),
               ("compression_scale", 1.0, "–", "scale of the damper force in compression", "positive")),
    "bump_stop": (("clearance_shift", 0.0, "m", "shift of the bump stop table along compression", None),),
    "rebound_stop": (("clearance_shift", 0.0, "m", "shift of the rebound stop table along extension", None),),
}
"""Parameters a ``kind = "table"`` element adds to the model (``<element>.<name>``):
name, default, unit, description, minimum (as :class:`Param`)."""

RATIO_DOC = ("installation (motion) ratio: the element's displacement per unit of wheel travel; its force "
             "acts at the wheel times the ratio (a rate k on the element is k·MR² at the wheel)")
"""What a motion ratio is, for the reference."""


PARAMS_NOTES = {
    "sdof": "With several axes a parameter is one number for all axes, a list with one value per axis, "
            "or set per axis by its suffixed name (damping_y).",
    "half_car": "Axle values are the sums of the axle's two corners (pitch-plane model).",
    "full_car": "Corner parameters are per corner (front_spring_stiffness is one front corner's spring).",
}
"""What the parameter table of a model kind needs said beyond the parameters."""


def group_names(kind: str) -> tuple[str, ...]:
    """Corner-group prefixes of a vehicle model kind."""
    return ("",) if kind == "quarter_car" else ("front", "rear")


def _slope(value):
    """>= 0"""
    return None if value >= 0 else f"must be >= 0 (a damper slope cannot be negative), got {value!r}"


def param_key(param: Param, kind: str = "float", doc: str = "", default=None) -> Key:
    """The ``[model.params]`` key of a model parameter: its default, unit and
    description (with ``doc`` appended), the parameter's check."""
    def check(value):
        return param.check(value)
    check.text = {"positive": "> 0", "nonnegative": ">= 0", None: "any finite value"}[param.minimum]
    return Key(param.name, kind, param.default if default is None else default, param.unit,
               param.description + doc, check)


def _element_params(kind: str) -> list[Key]:
    """[model.params] keys of the force elements of the vehicle ``kind``."""
    keys = []
    for prefix in group_names(kind):
        for role, params in TABLE_PARAMS.items():
            name = f"{prefix}_{role}" if prefix else role
            keys += [param_key(Param(f"{name}.{p}", d, u, desc, m), doc=f" (with [model.{name}] kind = \"table\")")
                     for p, d, u, desc, m in params]
        name = f"{prefix}_damper" if prefix else "damper"
        keys += [param_key(Param(f"{name}.{k}", 0.0, u, d, "positive" if k == "knee_velocity" else "nonnegative"),
                            doc=f" (with [model.{name}] kind = \"asymmetric\")", default=Derived(f"[model.{name}] {k}"))
                 for k, u, d in ASYMMETRIC]
        keys += _ratio_params(prefix)
    return keys


def _ratio_params(prefix: str) -> list[Key]:
    """[model.params] keys of the constant motion ratios of a corner group."""
    keys = []
    for role in ROLES:
        name = f"{prefix}_{role}" if prefix else role
        if role in elements.LINEAR_KEY:
            keys.append(param_key(Param(f"{name}_motion_ratio", 1.0, "–", f"linear {role}: {RATIO_DOC}"),
                                  doc=f"; giving it (or [model.{name}] motion_ratio) installs the linear {role}",
                                  default=Derived(f"[model.{name}] motion_ratio, else 1")))
        keys.append(param_key(Param(f"{name}.motion_ratio", 1.0, "–", f"{role.replace('_', ' ')} {RATIO_DOC}"),
                              doc=f" (with a constant [model.{name}] motion_ratio, kind table or asymmetric)",
                              default=Derived(f"[model.{name}] motion_ratio")))
    return keys


def _register() -> None:
    tables = [Key(role, "table", None, doc=f"quarter car: the {role.replace('_', ' ')} (default: linear)"
                  if role in ("spring", "damper") else f"quarter car: a {role.replace('_', ' ')} (default: none)")
              for role in ROLES]
    tables += [Key(f"{axle}_{role}", "table", None, doc=f"half and full car: the {axle} axle's "
                   f"{role.replace('_', ' ')}, as [model.{role}]", schema=f"model.{role}")
               for axle in ("front", "rear") for role in ROLES]
    register("model", "The model: its kind, parameters, initial state and force elements ([Models](models.md)).",
             Key("kind", "str", doc="the model", choices=tuple(REGISTRY)),
             Key("axes", "list[str]", Derived("one axis, names without suffix"),
                 doc="sdof only: one to three distinct axis names, e.g. [\"x\", \"y\", \"z\"]"),
             Key("params", "table", None, doc="parameter values; every parameter has a default"),
             Key("initial", "table", None, doc="initial state (default: 0, the static equilibrium)"),
             *tables, Key("tire", "table", None, doc="vehicle models: tyre contact"))
    register("model.initial", "Initial state, measured from the static equilibrium; the keys depend on "
             "[model] kind.")
    register("model.initial.sdof", "Initial displacement and velocity of the sdof model.",
             *(Key(k, "float_or_list", 0.0, u, f"initial {k}: a number for every axis or one per axis")
               for k, u in (("displacement", "m"), ("velocity", "m/s"))),
             base="model.initial", variant='kind = "sdof"')
    register("model.initial.vehicle", "Any state of the vehicle model by name.",
             entries=Key("<state>", default=0.0, unit="m, m/s, rad or rad/s",
                         doc="a state of the model (body_displacement, pitch, wheel_velocity_front, …)"),
             base="model.initial", variant='kind = "quarter_car", "half_car" or "full_car"')
    register("model.params", "Parameter values in SI units; the keys depend on [model] kind ([Models](models.md)).")
    for kind, module in REGISTRY.items():
        if kind == "sdof":
            keys = [param_key(p, "float_or_list", ": with several axes one number for all axes or a list, "
                                                   "one per axis") for p in module.PARAMS]
            entries = Key("<parameter>_<axis>", default=Derived("the parameter's"), unit="as the parameter",
                          doc="with several axes: one axis's value, e.g. damping_y")
        else:
            keys, entries = [param_key(p) for p in module.PARAMS] + _element_params(kind), None
        summary = module.__doc__.strip().splitlines()[0]
        register(f"model.params.{kind}", f"{summary} {PARAMS_NOTES.get(kind, '')}".strip(), *keys,
                 entries=entries, base="model.params", variant=f'kind = "{kind}"')
    for role in ROLES:
        what = role.replace("_", " ")
        register(f"model.{role}", f"A {what}; `kind` selects its keys. Sign conventions: "
                 "[Nonlinear elements](nonlinear.md).",
                 Key("kind", "str", KINDS[role][0], doc=f"the {what}'s law", choices=KINDS[role]),
                 Key("motion_ratio", "float|table", None, "–",
                     f"{RATIO_DOC}: a number (the parameter {role}.motion_ratio, or {role}_motion_ratio for "
                     "the linear kind) or a table over wheel travel; the element's table (and rate) is then on "
                     "its own side (default: none, ratio 1)", positive, schema="model.motion_ratio"))
        if "linear" in KINDS[role]:
            register(f"model.{role}.linear", f"The model's own linear {what} ({elements.LINEAR_KEY[role]}).",
                     base=f"model.{role}", variant='kind = "linear"')
        axis = AXIS[role]
        register(f"model.{role}.table", f"A piecewise-linear {what} through the points, extended linearly "
                 f"beyond them{', no force before the first point' if 'stop' in role else ''}: {SHAPES[role]}.",
                 Key(axis, "list[float]", unit=AXIS_UNIT[axis], doc=f"{axis} of the points, strictly increasing"),
                 Key("force", "list[float]", unit="N", doc="force at each point"),
                 base=f"model.{role}", variant='kind = "table"')
    register("model.damper.asymmetric", "A damper with its own slopes in rebound and compression, "
             "digressive above an optional knee velocity (the three knee keys go together).",
             *(Key(k, default=None if k in KNEE else REQUIRED, unit=u, doc=d,
                   check=positive if k == "knee_velocity" else _slope) for k, u, d in ASYMMETRIC),
             base="model.damper", variant='kind = "asymmetric"')
    register("model.motion_ratio", "A motion ratio that varies with wheel travel: piecewise linear between "
             "the points, held at its end values beyond them; the element's displacement is its integral "
             "from the design position ([Nonlinear elements](nonlinear.md#installation-ratios)).",
             Key("travel", "list[float]", unit="m", doc="wheel compression (bump positive, from the design "
                 "position) of the points, strictly increasing"),
             Key("ratio", "list[float]", unit="–", doc="the ratio at each point, > 0"))
    register("model.tire", "Tyre contact of every wheel.",
             Key("lift_off", "bool", False, doc="the tyre force cannot pull: a wheel may leave the road"))


_register()


# -- reading ----------------------------------------------------------------------------------------
def read(table: Table) -> tuple[Model, dict[str, float]]:
    """The model of the ``[model]`` table and its full parameter dict (the
    model's defaults where not given); a vehicle with a spring table gets its
    static equilibrium checked and reported (``model.static_report``)."""
    kind = SCHEMAS["model"].key("kind").read(table)
    options = _sdof_options(table) if kind == "sdof" else {}
    corner_groups = groups(table, kind) if kind in VEHICLES else []
    if any(g.nonlinear or g.installed for g in corner_groups):
        model = suspension.build(kind, corner_groups, **options)
    else:
        model = build(kind, **options)
    if kind != "sdof":
        model.initial_state = _vehicle_initial(table.table("initial"), model)
    values = _params(table.table("params"), model, options.get("axes", ("",)))
    table.finish()
    model.static_report = suspension.check_static(model, values, table) if model.static else None
    return model, model.param_dict(values)


def _sdof_options(table: Table) -> dict:
    """``axes`` and the initial displacement and velocity of the sdof model."""
    axes = SCHEMAS["model"].key("axes").read(table, default=[""])
    if axes != [""] and (not 1 <= len(axes) <= 3 or len(set(axes)) != len(axes)
                         or not all(a.isidentifier() for a in axes)):
        raise table.error("axes", f"must list one to three distinct axis names, got {axes!r}")
    init = table.table("initial")
    init.schema = "model.initial.sdof"
    options = {}
    for key in ("displacement", "velocity"):
        value = SCHEMAS[init.schema].key(key).read(init)
        if isinstance(value, list) and len(value) != len(axes):
            raise init.error(key, f"needs one value per axis ({len(axes)}), got {len(value)}")
        options[key] = value
    init.finish()
    options["axes"] = tuple(axes)
    return options


def _vehicle_initial(init: Table, model: Model) -> np.ndarray:
    init.schema = "model.initial.vehicle"
    state = SCHEMAS[init.schema].entries
    x0 = np.array([state.read(init, name=s) for s in model.states])
    init.finish()
    return x0


def _params(ptable: Table, model: Model, axes: tuple[str, ...]) -> dict[str, float]:
    """The given parameter values, checked. With several sdof axes a
    parameter's base name takes one value for every axis or a list."""
    ptable.schema = f"model.params.{model.kind}"
    values = {}
    bases = {q.name.rsplit("_", 1)[0] for q in model.params} if axes != ("",) else set()
    for key in ptable.data:
        if key in bases:  # sdof on several axes: one value for all axes, or a list
            value = ptable.get(key, kind="float_or_list")
            value = value if isinstance(value, list) else [value] * len(axes)
            if len(value) != len(axes):
                raise ptable.error(key, f"needs one value per axis ({len(axes)}), got {len(value)}")
            values.update({f"{key}_{a}": v for a, v in zip(axes, value)})
        elif key in model.param_names:
            values[key] = ptable.get(key)
    ptable.finish(list(model.param_names) + sorted(bases))
    for name, value in values.items():
        problem = model.param(name).check(value)
        if problem:
            key = name if name in ptable.data else name.rsplit("_", 1)[0]
            raise ptable.error(key, problem)
    return values


def groups(table: Table, kind: str) -> list[elements.Group]:
    """The corner groups of the ``[model]`` table for the vehicle ``kind``:
    the tyre table and every element table, marked used."""
    tire = table.table("tire")
    lift_off = SCHEMAS["model.tire"].key("lift_off").read(tire)
    tire.finish()
    params = table.data.get("params", {}) if isinstance(table.data.get("params", {}), dict) else {}
    out = []
    for prefix in group_names(kind):
        group = elements.Group(prefix, lift_off=lift_off)
        for role in ROLES:
            name = group.name(role)
            if name in table:
                element = _element(table.table(name), role, name)
            elif f"{name}_motion_ratio" in params:  # a linear element installed by its parameter alone
                element = elements.Element(role, "linear")
            else:
                continue
            linear = elements.LINEAR_KEY.get(role)
            replaced = f"{prefix}_{linear}" if prefix else linear
            if linear and element.kind != "linear" and replaced in params:
                raise table.error(f"params.{replaced}", f"given both here and as the {element.kind} "
                                  f"[model.{name}]: remove one of them")
            if linear and element.kind == "linear" and f"{name}_motion_ratio" in params:
                if element.motion_ratio is not None:
                    raise table.error(f"params.{name}_motion_ratio", f"given both here and as [model.{name}] "
                                      "motion_ratio: remove one of them")
                element.motion_ratio, element.params = _constant_ratio(f"{name}_motion_ratio", role, 1.0)
            group.elements[role] = element
        out.append(group)
    return out


def _element(t: Table, role: str, name: str) -> elements.Element:
    kind = SCHEMAS[f"model.{role}"].key("kind").read(t)
    ratio = SCHEMAS[f"model.{role}"].key("motion_ratio").read(t)
    t.schema = f"model.{role}.{kind}"
    ratio, ratio_params = _motion_ratio(ratio, role, f"{name}_motion_ratio" if kind == "linear"
                                        else f"{name}.motion_ratio")
    if kind == "linear":
        t.finish()
        return elements.Element(role, kind, params=ratio_params, motion_ratio=ratio)
    if kind == "asymmetric":
        return elements.Element(role, kind, params=_asymmetric(t, name) + ratio_params, motion_ratio=ratio)
    axis, schema = AXIS[role], SCHEMAS[t.schema]
    x, y = schema.key(axis).read(t), schema.key("force").read(t)
    if len(x) != len(y):
        raise t.error("force", f"needs one value per {axis} point ({len(x)}), got {len(y)}")
    x, y = _points(t, axis, x, y)
    _check_table(t, role, x, y)
    params = tuple(Param(f"{name}.{p}", d, u, desc, m) for p, d, u, desc, m in TABLE_PARAMS.get(role, ()))
    t.finish()
    return elements.Element(role, kind, elements.Curve(x, y, floor=role in ("bump_stop", "rebound_stop")),
                            params + ratio_params, ratio)


def _points(t: Table, axis: str, x: list, y: list) -> tuple[np.ndarray, np.ndarray]:
    """A table's points as arrays: at least two, ``axis`` strictly increasing."""
    if len(x) < 2:
        raise t.error(axis, f"needs at least two points, got {len(x)}")
    x, y = np.array(x), np.array(y)
    steps = np.diff(x)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise t.error(axis, f"points must increase strictly; point {k + 1} ({x[k + 1]!r}) "
                      f"does not exceed point {k} ({x[k]!r})")
    return x, y


def _constant_ratio(param: str, role: str, value: float) -> tuple[elements.MotionRatio, tuple[Param, ...]]:
    """A constant motion ratio held by the model parameter ``param``."""
    what = role.replace("_", " ")
    return elements.MotionRatio(param=param), (Param(param, value, "–", f"{what} {RATIO_DOC}"),)


def _motion_ratio(value, role: str, param: str):
    """(MotionRatio or None, its parameters) from a ``motion_ratio`` value:
    None, a number (the parameter ``param``) or a ``[model.motion_ratio]`` table."""
    if value is None:
        return None, ()
    if not isinstance(value, Table):
        return _constant_ratio(param, role, value)
    schema = SCHEMAS["model.motion_ratio"]
    travel, ratio = schema.key("travel").read(value), schema.key("ratio").read(value)
    if len(travel) != len(ratio):
        raise value.error("ratio", f"needs one value per travel point ({len(travel)}), got {len(ratio)}")
    travel, ratio = _points(value, "travel", travel, ratio)
    if np.any(ratio <= 0):
        k = int(np.argmax(ratio <= 0))
        raise value.error("ratio", f"must be > 0 at every point (an element moving against the wheel, or not "
                          f"at all, has no ratio); point {k} is {ratio[k]!r}")
    value.finish()
    return elements.MotionRatio(travel=travel, ratio=ratio), ()


def _check_table(t: Table, role: str, x: np.ndarray, y: np.ndarray) -> None:
    """The shape an element's table must have: a spring increasing, a damper
    monotone through (0, 0), a stop non-decreasing from zero force."""
    if role == "spring":
        if np.any(np.diff(y) <= 0):
            raise t.error("force", "a spring's force must increase strictly with compression")
    elif role == "damper":
        if np.any(np.diff(y) < 0):
            raise t.error("force", "a damper table must be monotone (force non-decreasing with velocity)")
        f0 = float(np.interp(0.0, x, y)) if x[0] <= 0.0 <= x[-1] else np.nan
        if not (x[0] <= 0.0 <= x[-1]) or abs(f0) > 1e-9 * max(np.abs(y).max(), 1.0):
            raise t.error("force", "a damper table must pass through (0, 0) (zero force at zero velocity)")
    else:
        if y[0] != 0.0:
            raise t.error("force", f"the first point of a stop must carry zero force, got {y[0]!r}")
        if np.any(np.diff(y) < 0):
            raise t.error("force", "a stop's force must not decrease")


def _asymmetric(t: Table, name: str) -> tuple[Param, ...]:
    """Parameters of ``kind = "asymmetric"`` with their config values as defaults."""
    schema = SCHEMAS[t.schema]
    values = {k: schema.key(k).read(t) for k in ("rebound", "compression")}
    knee = [k for k in KNEE if k in t]
    if knee and len(knee) != 3:
        missing = [k for k in KNEE if k not in knee]
        raise t.error(missing[0], "missing: the knee keys knee_velocity, rebound_high and "
                      "compression_high go together")
    if knee:
        values.update({k: schema.key(k).read(t) for k in KNEE})
    t.finish()
    return tuple(Param(f"{name}.{key}", values[key], unit, desc, "positive" if key == "knee_velocity"
                       else "nonnegative") for key, unit, desc in ASYMMETRIC if key in values)

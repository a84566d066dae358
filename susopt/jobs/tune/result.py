"""The result of ``susopt tune``: result.json, trajectory.csv (pareto.csv,
uncertainty.csv), tuned.toml and the figures.

``tuned.toml`` is the config as loaded (its ``extends`` chain merged) with the
tuned design applied, runnable as it is (``susopt simulate OUT/tuned.toml``
gives the tuned metrics): model parameters in ``[model.params]``, the keys of
an asymmetric damper in its table, the road height in ``[road]``, controller
parameters in their ``[controllers.<name>]`` table, and every scale of an
element table folded into the table (:func:`fold_scales`), so the tuned
damper and stops are written as curves ready to paste.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field
from pathlib import Path

from ...config import inherit
from ...config.load import FILE_KEYS
from ...config.model import AXIS, TABLE_PARAMS
from ...metrics.registry import LIFT_OFF, wheel_lift_off
from ...output.results import Result
from .figures import comparison_figure, elements_figure, pareto_figure, uncertainty_figure


def _params_table(data: dict) -> dict:
    """``[model.params]`` of the tables ``data`` (created when absent)."""
    return data.setdefault("model", {}).setdefault("params", {})


def _pop_param(params: dict, name: str) -> None:
    """Remove the parameter ``name`` from a ``[model.params]`` table, given
    quoted ("damper.rebound_scale") or as a TOML dotted key (a sub-table)."""
    params.pop(name, None)
    head, _, tail = name.partition(".")
    if tail and isinstance(params.get(head), dict):
        params[head].pop(tail, None)
        if not params[head]:
            del params[head]


def fold_scales(table: dict, role: str, design: dict, name: str) -> dict:
    """The element table ``table`` of ``role`` (``[model.<name>]``) with the
    scale parameters of the design folded in: a damper table's forces
    times ``<name>.rebound_scale`` in rebound (velocity > 0) and
    ``<name>.compression_scale`` in compression, with the point (0, 0) added
    if it is missing (the kink of two scales); a stop table's abscissa moved
    by ``<name>.clearance_shift`` (the force f(q − shift) of the model)."""
    table = dict(table)
    if role == "damper" and table.get("kind") == "table":
        velocity, force = list(table["velocity"]), list(table["force"])
        if 0.0 not in velocity:
            k = sum(v < 0 for v in velocity)
            velocity.insert(k, 0.0)
            force.insert(k, 0.0)
        rebound, compression = design[f"{name}.rebound_scale"], design[f"{name}.compression_scale"]
        table["velocity"] = velocity
        table["force"] = [float(f * rebound if v > 0 else f * compression if v < 0 else 0.0)
                          for v, f in zip(velocity, force)]
    elif role in ("bump_stop", "rebound_stop"):
        shift = design[f"{name}.clearance_shift"]
        table[AXIS[role]] = [float(x + shift) for x in table[AXIS[role]]]
    return table


def _role(table_name: str) -> str:
    """The element role of a ``[model]`` table name (``front_damper`` -> ``damper``)."""
    return table_name.removeprefix("front_").removeprefix("rear_")


def element_of(name: str, tables: dict) -> tuple[str, str] | None:
    """(element table name, key) of a design variable of an element
    (``damper.rebound_scale``, ``front_damper.rebound``) whose table is in
    ``tables`` (``[model]``), or None."""
    head, _, key = name.partition(".")
    return (head, key) if key and _role(head) in AXIS and isinstance(tables.get(head), dict) else None


def _scales(table_name: str) -> set[str]:
    """The scale keys of an element table (folded into it, :func:`fold_scales`)."""
    return {key for key, *_ in TABLE_PARAMS.get(_role(table_name), ())}


def tuned_tables(source, design: dict, variables: dict, name: str) -> dict:
    """The merged tables of the config ``source`` (:class:`susopt.config.inherit.Source`)
    with the tuned ``variables`` applied and every element scale of the
    complete parameter dict ``design`` folded into its table (the scale
    parameters then removed); relative file names (``FILE_KEYS``) made
    absolute, so the file runs from any folder; named ``name``."""
    data = copy.deepcopy(source.data)
    model, params = data.setdefault("model", {}), _params_table(data)
    for var, value in variables.items():
        value, element = float(value), element_of(var, model)
        if var.startswith("controllers."):
            *path, key = var.split(".")
            node = data
            for part in path:
                node = node.setdefault(part, {})
            node[key] = value
        elif var.startswith("road."):
            data.setdefault("road", {})[var.split(".", 1)[1]] = value
        elif element and element[1] not in _scales(element[0]):  # an asymmetric damper's key: in its table
            model[element[0]][element[1]] = value
            _pop_param(params, var)
        elif not element:  # scales are folded below, from the design
            params[var] = value
    for table_name, table in list(model.items()):
        if isinstance(table, dict) and _scales(table_name) and (_role(table_name) != "damper"
                                                                 or table.get("kind") == "table"):
            model[table_name] = fold_scales(table, _role(table_name), design, table_name)
            for key in _scales(table_name):
                _pop_param(params, f"{table_name}.{key}")
    if not params:
        del model["params"]
    _absolute_files(data, source.folder)
    data["name"] = name
    return data


def _absolute_files(data: dict, folder: Path) -> None:
    """Every relative file name at a key of ``FILE_KEYS`` (``*`` any name) resolved against ``folder``."""
    for pattern in FILE_KEYS:
        nodes = [data]
        *path, key = pattern.split(".")
        for part in path:
            nodes = [n[k] for n in nodes for k in (n if part == "*" else [part])
                     if isinstance(n, dict) and isinstance(n.get(k), dict)]
        for node in nodes:
            value = node.get(key)
            if isinstance(value, str) and not Path(value).is_absolute():
                node[key] = os.path.abspath(folder / value)


@dataclass
class TuneResult(Result):
    """What :func:`tune` returns: the numbers of ``result.json`` as attributes
    (:meth:`as_dict`), the baseline and tuned trajectories, the per-start
    records and the Pareto front; under ``[tune.uncertainty]`` the
    ``uncertainty`` block (the Monte-Carlo check) and its ``samples``
    (:class:`susopt.analysis.montecarlo.MonteCarlo`). Nothing is written until :meth:`save`.

    ``status``: ``optimal``, ``infeasible`` or ``not_converged``
    (:data:`susopt.jobs.tune.run.STATUSES`); ``solver_status``: the solver's
    own status of the reported design's last solve (IPOPT's words)."""

    status: str
    solver_status: str
    variables: dict
    baseline: dict
    tuned: dict
    objective: dict
    solver: dict
    constraints: dict
    starts: list
    pareto: list | None
    units: dict = field(default_factory=dict)
    scenarios: dict | None = None
    trajectories: dict = field(repr=False, default_factory=dict)
    figure_options: dict = field(repr=False, default_factory=dict)
    tuned_config: dict | None = field(repr=False, default=None)
    """The config's tables with the tuned design applied (:func:`tuned_tables`;
    None for a tune without a config, e.g. of a bare simulation)."""
    uncertainty: dict | None = None
    samples: object = field(repr=False, default=None)

    @property
    def feasible(self) -> bool:
        return all(c["satisfied"] for c in self.constraints.values()) and not self.unmet_chance()

    def unmet_chance(self) -> list[str]:
        """One line per chance constraint the Monte-Carlo check of the tuned design does not meet."""
        chance = (self.uncertainty or {}).get("tuned", {}).get("chance_constraints", {})
        return [f"P({m} <= {c['limit']:g}) = {c['monte_carlo']:.4g} (95 % Wilson interval {c['ci95'][0]:.4g} to "
                f"{c['ci95'][1]:.4g}) < {c['probability']:g} (tune.constraints.{m})"
                for m, c in chance.items() if not c["met"]]

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("status", "solver_status", "variables", "baseline", "tuned",
                                             "objective", "solver", "constraints", "starts")}
        if self.pareto is not None:
            out["pareto"] = self.pareto
        if self.scenarios is not None:
            out["aggregate"] = self.figure_options["aggregate"]
            out["scenarios"] = self.scenarios
        if LIFT_OFF in self.tuned:
            out["wheel_lift_off"] = {"baseline": wheel_lift_off(self.baseline), "tuned": wheel_lift_off(self.tuned)}
        if self.uncertainty is not None:
            out["uncertainty"] = self.uncertainty
        out["units"] = self.units
        return out

    def to_frame(self):
        """Baseline and tuned trajectories side by side (``trajectory.csv``):
        column ``t``, then ``baseline.<column>`` and ``tuned.<column>`` (with
        scenarios ``<scenario>.baseline.<column>``, ``<scenario>.tuned.<column>``;
        the qualifier-dot scheme of every command's tables)."""
        import pandas as pd
        frames = {label.replace(": ", "."): traj.frame() for label, traj in self.trajectories.items()}
        first = next(iter(frames.values()))
        return pd.concat([first[["t"]], *(f.drop(columns="t").add_prefix(f"{label}.") for label, f in frames.items())],
                         axis=1)

    def pareto_frame(self):
        """The Pareto front (``pareto.csv``), or None without a front."""
        import pandas as pd
        return None if self.pareto is None else pd.DataFrame(self.pareto)

    @property
    def element_variables(self) -> list[str]:
        """The tuned variables of force elements (``damper.rebound_scale``, …)."""
        model = next(iter(self.trajectories.values())).model
        tables = {g.name(role) for g in model.groups.values() for role in g.elements}
        return [v for v in self.variables if v.split(".", 1)[0] in tables]

    def tuned_toml(self) -> str | None:
        """The text of ``tuned.toml`` (None without a config): a comment
        saying what it is, then :attr:`tuned_config`."""
        if self.tuned_config is None:
            return None
        design = ", ".join(f"{k} = {float(v)!r}" for k, v in self.variables.items())
        return (f"# susopt tune ({self.status}): the config with the tuned design applied, element scales "
                f"folded into their tables;\n# runs as it is: susopt simulate tuned.toml\n# tuned: {design}\n"
                + inherit.dumps(self.tuned_config))

    def plot(self) -> dict:
        """Figures (not saved): ``comparison``, with a front ``pareto``,
        ``elements`` (baseline against tuned element curves) when element
        parameters were tuned, under ``[tune.uncertainty]`` ``uncertainty``
        (the Monte-Carlo histograms)."""
        figures = {"comparison": comparison_figure(self)}
        if self.pareto:
            figures["pareto"] = pareto_figure(self)
        if self.element_variables:
            figures["elements"] = elements_figure(self)
        if self.samples is not None:
            figures["uncertainty"] = uncertainty_figure(self.samples, self.uncertainty)
        return figures

    command = "tune"

    def _write(self, folder) -> None:
        """result.json, trajectory.csv (pareto.csv, uncertainty.csv), tuned.toml;
        the figures: comparison.png (pareto.png, elements.png, uncertainty.png)."""
        folder.json("result.json", self.as_dict())
        folder.csv("trajectory.csv", self.to_frame())
        if self.pareto:
            folder.csv("pareto.csv", self.pareto_frame())
        if self.tuned_config is not None:
            folder.text("tuned.toml", self.tuned_toml())
        if self.samples is not None:
            folder.csv("uncertainty.csv", self.samples.frame())

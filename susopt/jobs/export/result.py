"""The result of ``susopt export``: the controller's C, its harness, test vectors and README."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...output.results import Result
from .templates import HARNESS, README, ROAD, TARGET_FLAGS, gcc_command


def columns(ctrl) -> tuple[list[str], list[str], list[str]]:
    """Names of the test-vector columns: measurement, road preview, force."""
    model = ctrl.plant.model
    meas = list(ctrl.sensors) or [f"state.{n}" for n in model.states]
    road = [f"road.{n}.{i}" for i in range(ctrl.n_road) for n in model.disturbances]
    return meas, road, [f"force.{n}" if n != "force" else "force" for n in model.inputs]


def test_vectors(ctrl, run):
    """One row per controller step of the closed-loop ``run``: the measurement
    the controller saw, the road preview it got, the force it computed."""
    import pandas as pd
    meas, road, force = columns(ctrl)
    n = run.sent.shape[1]
    R = (np.stack([run.road[:, j:j + ctrl.n_road].ravel(order="F") for j in range(n)]) if ctrl.n_road
         else np.zeros((n, 0)))
    return pd.DataFrame(np.hstack([run.measurements.T, R, run.sent.T]), columns=[*meas, *road, *force])


class Export(Result):
    """A controller ready to be written as C (:func:`export`): ``controller``,
    ``name`` (of the executable: an :data:`susopt.output.names.IDENTIFIER`), ``vectors`` (the test-vector frame),
    ``forces`` (n_steps × n_u, the Python forces), ``run`` (the closed-loop
    :class:`susopt.controllers.ClosedLoopRun` they come from) and ``build`` (the
    gcc command)."""

    command = "export"

    def __init__(self, controller, name: str, vectors, run):
        self.controller, self.name, self.vectors, self.run = controller, name, vectors, run
        self.forces = run.sent.T.copy()
        self.build = gcc_command(name)

    def to_frame(self):
        return self.vectors

    def _write(self, folder) -> None:
        ctrl = self.controller
        for name in ("osqp", "controller_fns.c", "controller_fns.h"):
            folder.path(name)
        sizes = write_c(ctrl, folder.stage)
        folder.text("main.c", HARNESS.format(**sizes))
        folder.csv("test_vectors.csv", self.vectors)
        targets = "\n".join(f"- {what}: `{flags}`" for what, flags in TARGET_FLAGS.items())
        n_in, n_u = sizes["n_meas"] + sizes["n_road_values"], sizes["n_u"]
        folder.text("README.md", README.format(name=self.name, command=self.build, targets=targets, dt=ctrl.dt,
                                               N=ctrl.N, delay=ctrl.delay, sensors=", ".join(columns(ctrl)[0]),
                                               road=ROAD[bool(ctrl.n_road)].format(n=ctrl.n_road),
                                               commands=", ".join(f"{self.name}.command.{n}"
                                                                  for n in ctrl.plant.model.inputs),
                                               n_in=n_in, n_u=n_u, max_line=64 * (n_in + n_u) + 64))


def write_c(ctrl, directory, export_symbols: bool = True) -> dict[str, int]:
    """Write the C of the MPC ``ctrl`` into the folder ``directory``:
    ``osqp/`` (OSQP's code generation of the QP of a freshly set-up solver,
    where the Python run starts) and ``controller_fns.c/.h`` (CasADi's code
    generation of its ``pre``, ``post`` and ``shift``). Returns the sizes of
    the C arrays (the keys of :data:`~.templates.HARNESS`). ``export_symbols=False``
    leaves the controller functions unexported, for a library exporting its
    own API (the MPC FMU of :mod:`.fmu`)."""
    import casadi as ca
    ctrl.reset()
    ctrl.solver.codegen(str(Path(directory, "osqp")), parameters="matrices", extension_name=None,
                        force_rewrite=True)
    gen = ca.CodeGenerator("controller_fns.c", {"with_header": True, "with_export": export_symbols})
    for f in (ctrl.pre, ctrl.post, ctrl.shift):
        gen.add(f)
    gen.generate(str(directory) + "/")
    return dict(n_meas=ctrl.n_measure, n_road_values=ctrl.discrete.L0.shape[1] * ctrl.n_road,
                n_u=ctrl.layout["nu"], n_state=ctrl.n_state, n_est=ctrl.post.size1_in(2),
                n_var=ctrl.qp["A"].shape[1], n_con=ctrl.qp["A"].shape[0])

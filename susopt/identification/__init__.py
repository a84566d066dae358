"""Identification from measured data: ``susopt identify CONFIG [--out DIR]``.

Python API::

    import susopt
    result = susopt.identify("configs/identify_mr_damper.toml")
    result.parameters["c0a"]   # {"value": ..., "std_error": ..., "ci95": [lo, hi]}
    result.validation          # {"force": {"rmse": ..., "nrmse": ..., "r2": ...}}
    result.save("results/identify_mr_damper")

Modules: :mod:`.systems` (damper component and vehicle models),
:mod:`.data` (records), :mod:`.rollout` (compiled rollout with exact
sensitivities and stability-bounded substeps), :mod:`.estimator`
(Levenberg-Marquardt, covariance), :mod:`.problem` (residuals, multiple
shooting, statistics), :mod:`.fit` (the driver), :mod:`.result`,
:mod:`.params` (params.toml and the bridge to ``susopt control``).
"""

from __future__ import annotations

import sys

from ..errors import SolverError
from .config import IdentifyConfig, load
from .fit import identify
from .result import IdentifyResult

__all__ = ["IdentifyConfig", "IdentifyResult", "cli", "identify", "load", "load_config"]

load_config = load
"""The CLI's loader for this command (the identify config is not a vehicle config)."""


def cli(config, out, args) -> int:
    """``susopt identify CONFIG [--out DIR]``: estimate, write the files, print a summary."""
    result = identify(config)
    result.save(out)
    print(result.to_frame().to_string(index=False))
    for part in ("fit", "validation"):
        for name, s in (getattr(result, part) or {}).items():
            print(f"{part} {name}: rmse {s['rmse']:.4g}, nrmse {s['nrmse']:.4f}, r2 {s['r2']:.4f}")
    for item in result.poorly_identified:
        print(f"poorly identified: {item['hint']}", file=sys.stderr)
    print(f"wrote {out}/identified.json, fit.csv, fit.png, params.toml"
          + (", validation.csv" if result.validation is not None else "") + f" ({result.wall_time:.1f} s)")
    if not result.converged:
        raise SolverError(f"the estimator did not converge ({result.estimator['message']}); "
                          f"the best estimate is written to {out}", result.estimator["message"])
    return 0

"""``susopt identify``: model parameters from a measured record (:func:`.run.identify`).

    import susopt
    result = susopt.identify("configs/identify_mr_damper.toml")
    result.parameters["c0a"]   # {"value", "std_error", "ci95", "std_error_robust", "ci95_robust"}
    result.validation          # {"force": {"rmse": ..., "nrmse": ..., "r2": ...}}
    result.save("results/identify_mr_damper")

:mod:`.spec` the identify config (its own ``[model]`` and ``[identify]``) and :mod:`.data`
the records; :mod:`.systems` what can be identified (damper component and vehicle models);
:mod:`.problem` residuals and exact Jacobians, multiple shooting and statistics; :mod:`.lsq`
bounded Levenberg–Marquardt and the white-noise covariance; :mod:`.uncertainty` the
covariance allowing for autocorrelated residuals (HAC sandwich); :mod:`.run` the driver;
:mod:`.result`, :mod:`.figures` and :mod:`.params` (params.toml).
"""

from .result import IdentifyResult
from .run import identify
from .spec import IdentifyConfig, load

__all__ = ["IdentifyConfig", "IdentifyResult", "identify", "load"]

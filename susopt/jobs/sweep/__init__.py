"""``susopt sweep``: vectorised, resumable sensitivity sweeps (:func:`.run.sweep`).

:mod:`.spec` the ``[sweep]`` table; :mod:`.evaluate` the compiled evaluation of designs;
:mod:`.run` the chunked, resumable run (:mod:`.checkpoint`, :mod:`.distributed` on Dask);
:mod:`.conditions` the best design per operating condition and over the worst one;
:mod:`.result` and :mod:`.figures`.
"""

from .result import SweepResult
from .run import sweep
from .spec import SweepSpec, section

__all__ = ["SweepResult", "SweepSpec", "section", "sweep"]

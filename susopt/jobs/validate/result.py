"""The result of ``susopt validate``: validation.csv, validation.json, validation.png."""

from __future__ import annotations

from ...output.results import Result
from .figures import figure


class ValidateResult(Result):
    """What ``susopt validate`` reports: the error ``table`` (method, dt,
    max_abs_error), the observed order per method (``methods``: NaN with
    ``asymptotic`` false when the ladder is not in the asymptotic range,
    ``local_orders`` beside it) and the reference used."""

    command = "validate"

    def __init__(self, summary: dict):
        self.summary = summary
        self.table = summary["table"]
        self.methods, self.reference = summary["methods"], summary["reference"]

    def to_frame(self):
        return self.table

    def plot(self) -> dict:
        return {"validation": figure(self.summary)}

    def _write(self, folder):
        folder.csv("validation.csv", self.table)
        folder.json("validation.json", {**{k: v for k, v in self.summary.items() if k != "table"},
                                        "units": {"t_end": "s", "dt": "s", "errors": "m", "reference_error": "m",
                                                  "fit_dt": "s", "observed_order": "–",
                                                  "local_orders": "–"}})

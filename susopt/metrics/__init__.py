"""Metrics: one definition each, in one registry (:mod:`.registry`), each
computed by the object of its form (:mod:`.forms`: numpy definition,
streamed accumulator, NLP reformulation)."""

from .forms import FORMS, Form, register_form
from .limits import Limit
from .registry import BAND, REGISTRY, Metric, available, evaluate, measure, register, summary, unit, wheel_lift_off

__all__ = ["BAND", "FORMS", "REGISTRY", "Form", "Limit", "Metric", "available", "evaluate", "measure", "register",
           "register_form", "summary", "unit", "wheel_lift_off"]

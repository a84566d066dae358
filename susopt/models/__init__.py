"""Model registry: ``kind`` name -> the module that builds it.

Every module of this package that defines ``KIND`` (the ``[model] kind`` of
configs), ``PARAMS`` (its :class:`Param` list) and ``build(**options)`` is a
model: adding a model is adding one file here.
"""

import importlib
import pkgutil

from .base import GRAVITY, Mode, Model, Param

REGISTRY = {}
"""``[model] kind`` -> model module (with ``KIND``, ``PARAMS``, ``build``)."""

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    _module = importlib.import_module(f".{_info.name}", __name__)
    if hasattr(_module, "KIND"):
        REGISTRY[_module.KIND] = _module

__all__ = ["GRAVITY", "Mode", "Model", "Param", "REGISTRY", "build"]


def build(kind: str, **options) -> Model:
    """Build the model ``kind`` (a key of ``REGISTRY``) with builder options."""
    return REGISTRY[kind].build(**options)

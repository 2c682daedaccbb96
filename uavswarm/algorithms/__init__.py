"""The learners, one package each, found by name.

A learner is a package ``uavswarm/algorithms/<kind>/`` whose ``__init__`` names its ``KIND``
(the ``kind:`` of its ``conf/model/*.yaml`` presets), its config dataclass ``CONFIG``, the
validator ``config_from_dict`` (a plain dict in, ``CONFIG`` or one clear
:class:`~uavswarm.errors.UavswarmError` out, importing no torch) and ``algorithm_class()``,
which imports and returns its :class:`~uavswarm.rl.algorithm.Algorithm` subclass. Adding a
learner is adding such a package and a preset (README, "Adding a learner"); the registry
discovers it, in the manner of BenchMARL's algorithm configs and their ``associated_class()``.
A package without ``KIND`` (the generalist, which trains across maps rather than on one case)
is not a learner of this loop and is passed by.
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType

from uavswarm.errors import UavswarmError


def registry() -> dict[str, ModuleType]:
    """``kind -> learner package`` for every package under ``uavswarm/algorithms/``."""
    found = {}
    for info in pkgutil.iter_modules(__path__):
        if info.ispkg:
            package = importlib.import_module(f"{__name__}.{info.name}")
            if hasattr(package, "KIND"):
                found[package.KIND] = package
    return found


def learner(kind: str) -> ModuleType:
    """The package of learner ``kind``; an unknown kind is one clear error."""
    found = registry()
    if kind not in found:
        raise UavswarmError(f"model.kind must be one of {', '.join(sorted(found))}, got {kind!r}")
    return found[kind]

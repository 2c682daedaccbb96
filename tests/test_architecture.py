"""Imports point down the rooms of ``uavswarm``: a lower room never imports a higher one.

:data:`ROOMS` is the rule book. At the bottom ``errors``, ``seeding`` and ``results`` import
nothing of uavswarm but ``errors``; ``validation`` (config checks) adds those and ``task``;
``task`` imports the bottom; ``rl`` imports ``task`` and the bottom; an algorithm
``algorithms.<name>`` imports ``rl``, ``task``, the bottom, ``validation``, its own package and the
shared ``algorithms`` modules, never another algorithm; ``planners`` imports ``task``, ``errors``,
``results``, the generalist's ``policy`` module (``planner=policy`` flies it) and its ``paths``
(the kept matrix of path lengths, dropped before a timed plan); ``analysis``
imports ``errors``, ``results``, ``task.maps``, ``task.plots``, ``planners.plan_file`` and
``planners.core``, and never torch. The entry points (``train``, ``plan``, ``report``,
``compare``, ``bench``, ``cli``, ``config``, ``generalist``) import anything. Every
``import`` statement counts, those inside functions too, so a lazy import cannot hide a wrong
direction; one subprocess checks that the analysis really loads without torch.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "uavswarm"
FOUNDATION = ("uavswarm.errors", "uavswarm.seeding", "uavswarm.results")
ENTRY_POINTS = tuple(
    f"uavswarm.{name}"
    for name in (
        "train",
        "plan",
        "report",
        "compare",
        "budget",
        "ablation",
        "publish",
        "bench",
        "cli",
        "config",
        "generalist",
    )
)
# the package-level modules every algorithm may share; any other uavswarm.algorithms.X is one algorithm
ALGORITHMS_COMMON = ("uavswarm.algorithms", "uavswarm.algorithms.common", "uavswarm.algorithms.base")
TORCH = ("torch", "tensordict", "torchrl")


def module_name(path: Path) -> str:
    """``uavswarm/task/maps.py`` -> ``uavswarm.task.maps``; a package's ``__init__.py`` is the package."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def inside(module: str, packages: tuple[str, ...]) -> bool:
    """Whether ``module`` is one of ``packages`` or lies inside one."""
    return any(module == p or module.startswith(p + ".") for p in packages)


@dataclass(frozen=True)
class Room:
    """Modules of one room and what they may import (the room itself always included)."""

    name: str
    members: tuple[str, ...]  # the room's packages or modules
    allowed: tuple[str, ...]  # packages or modules it may import, and everything inside them
    forbidden_third_party: tuple[str, ...] = ()

    def may_import(self, importer: str, imported: str) -> bool:
        return inside(imported, self.members + self.allowed)


@dataclass(frozen=True)
class AlgorithmsRoom(Room):
    """An algorithm imports its own package and the shared modules, never another algorithm."""

    def may_import(self, importer: str, imported: str) -> bool:
        if imported in ALGORITHMS_COMMON or inside(imported, self.allowed):
            return True
        own = ".".join(importer.split(".")[:3])  # uavswarm.algorithms.<name>
        return own not in ALGORITHMS_COMMON and inside(imported, (own,))


ROOMS = (
    Room("package", ("uavswarm",), ()),  # uavswarm/__init__.py runs before every import of a submodule
    Room("errors", ("uavswarm.errors",), ()),
    Room("seeding", ("uavswarm.seeding",), ("uavswarm.errors",)),
    Room("results", ("uavswarm.results",), ("uavswarm.errors",)),
    Room("validation", ("uavswarm.validation",), (*FOUNDATION, "uavswarm.task")),
    Room("task", ("uavswarm.task",), FOUNDATION),
    Room("rl", ("uavswarm.rl",), (*FOUNDATION, "uavswarm.task")),
    AlgorithmsRoom(
        "algorithms", ("uavswarm.algorithms",), (*FOUNDATION, "uavswarm.validation", "uavswarm.task", "uavswarm.rl")
    ),
    # the policy planner flies the generalist's network (its one module meant for flying it); the
    # table drops the kept path lengths (paths) so that every timed plan starts from nothing
    Room(
        "planners",
        ("uavswarm.planners",),
        (
            *("uavswarm.errors", "uavswarm.results", "uavswarm.task"),
            *("uavswarm.algorithms.generalist.policy", "uavswarm.algorithms.generalist.paths"),
        ),
    ),
    Room(
        "analysis",
        ("uavswarm.analysis",),
        (
            "uavswarm.errors",
            "uavswarm.results",
            "uavswarm.task.maps",
            "uavswarm.task.plots",
            "uavswarm.planners.plan_file",
            "uavswarm.planners.core",
        ),
        forbidden_third_party=TORCH,
    ),
    Room(
        "export",
        ("uavswarm.export",),
        (
            "uavswarm.errors",
            "uavswarm.results",
            "uavswarm.task.maps",
            "uavswarm.task.plots",
            "uavswarm.task.georef",
            "uavswarm.planners.plan_file",
            "uavswarm.planners.check",
            "uavswarm.export",
        ),
        forbidden_third_party=TORCH,
    ),
    Room("entry points", ENTRY_POINTS, ("uavswarm",)),
)


def room_of(module: str) -> Room:
    """The room of ``module``: the one whose members name it most closely (the package room last)."""
    matches = [room for room in ROOMS if inside(module, room.members)]
    return max(matches, key=lambda room: max(len(m) for m in room.members if inside(module, (m,))))


class Import(NamedTuple):
    line: int
    name: str  # the imported module (for ``from x import y``: x.y when that is a module, else x)


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute module named by ``from ... import`` in ``module`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
    base = package.rsplit(".", node.level - 1)[0]
    return f"{base}.{node.module}" if node.module else base


def imports_of(module: str) -> list[Import]:
    """Every module that ``module`` imports, anywhere in its source."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(module, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append(Import(node.lineno, sub if sub in MODULES else base))
    return found


def points_the_wrong_way(room: Room, module: str, imported: str) -> bool:
    """Whether ``module`` of ``room`` may not import ``imported`` (a uavswarm or third-party module)."""
    top = imported.split(".")[0]
    if top != "uavswarm":
        return top in room.forbidden_third_party
    return imported != "uavswarm" and not room.may_import(module, imported)


def violations(room: Room) -> list[str]:
    """One line per import of a module of ``room`` that points the wrong way: file, line, what."""
    return [
        f"{MODULES[module].relative_to(ROOT)}:{imp.line}: {module} imports {imp.name}"
        for module in MODULES
        if room_of(module) is room
        for imp in imports_of(module)
        if points_the_wrong_way(room, module, imp.name)
    ]


def test_every_module_has_a_room():
    homeless = [m for m in MODULES if m != "uavswarm" and room_of(m).name == "package"]
    assert not homeless, f"modules outside every room (add them to ROOMS in {Path(__file__).name}): {homeless}"


@pytest.mark.parametrize("room", ROOMS, ids=lambda r: r.name)
def test_imports_point_down(room):
    wrong = violations(room)
    allowed = ", ".join(room.allowed) or "nothing else in uavswarm"
    banned = f"; never {', '.join(room.forbidden_third_party)}" if room.forbidden_third_party else ""
    assert not wrong, (
        f"{room.name} ({', '.join(room.members)}) may import {allowed}{banned}; these imports do not:\n"
        + "\n".join(wrong)
    )


def test_the_checker_sees_imports_inside_functions_and_relative_ones(tmp_path, monkeypatch):
    fake = tmp_path / "fake.py"
    fake.write_text("def f():\n    import torch\n    from ..rl import nets\n    from . import sweep, table\n")
    monkeypatch.setitem(MODULES, "uavswarm.analysis.fake", fake)
    found = imports_of("uavswarm.analysis.fake")
    assert found == [
        (2, "torch"),
        (3, "uavswarm.rl.nets"),
        (4, "uavswarm.analysis.sweep"),
        (4, "uavswarm.analysis.table"),
    ]
    analysis = room_of("uavswarm.analysis.fake")
    wrong = [name for _, name in found if points_the_wrong_way(analysis, "uavswarm.analysis.fake", name)]
    assert wrong == ["torch", "uavswarm.rl.nets"]


def test_an_algorithm_may_not_import_another():
    algorithms = room_of("uavswarm.algorithms.dqn.algorithm")
    assert not points_the_wrong_way(algorithms, "uavswarm.algorithms.dqn.algorithm", "uavswarm.algorithms.dqn.memory")
    assert not points_the_wrong_way(algorithms, "uavswarm.algorithms.dqn", "uavswarm.algorithms.common")
    assert points_the_wrong_way(algorithms, "uavswarm.algorithms.dqn.algorithm", "uavswarm.algorithms.paper.learner")
    assert points_the_wrong_way(algorithms, "uavswarm.algorithms", "uavswarm.algorithms.paper")


def test_analysis_loads_without_torch():
    modules = ("report", "compare", "sweep", "table", "markdown", "stats")
    code = (
        f"import sys, {', '.join(f'uavswarm.analysis.{m}' for m in modules)}\n"
        f"print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in {TORCH!r})))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [], f"importing the analysis loads {done.stdout.strip()}"

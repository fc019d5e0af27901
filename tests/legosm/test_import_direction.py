"""legosm must never import the bench, MuJoCo, gymnasium or typer (ARCHITECTURE §1)."""
from __future__ import annotations

import ast
from pathlib import Path

FORBIDDEN = {"sim", "mujoco", "gymnasium", "typer", "worlds"}
ROOT = Path(__file__).resolve().parents[2] / "legosm"


def test_legosm_imports_nothing_from_the_bench():
    offenders = []
    for path in ROOT.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{path.relative_to(ROOT.parent)}:{node.lineno} imports {n}"
                          for n in names if n.split(".")[0] in FORBIDDEN]
    assert not offenders, "\n".join(offenders)

"""The layout is the architecture (issue 20): no import cycle between any two modules of legosm, sim and
worlds (imports inside functions count too, so none can be hiding one), no ``sys.path`` edits, and the
bench's packages are the folders the design names."""
from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("legosm", "sim", "worlds")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


def _import_graph() -> nx.DiGraph:
    mods = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(mods)
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = mod.split(".")[: len(mod.split(".")) - node.level + (1 if is_pkg else 0)]
                    base = ".".join(anchor + ([base] if base else []))
                # `from pkg import name` depends on pkg.name when that is a module, else on pkg.
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                while t and t not in mods:  # `import a.b.c` of a non-module attribute: its longest module prefix
                    t = t.rpartition(".")[0]
                if t and t != mod:
                    g.add_edge(mod, t)
    return g


def test_no_import_cycle_anywhere():
    g = _import_graph()
    assert g.number_of_edges() > 100  # the graph is real
    cycles = [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def test_package_parent_is_not_imported_by_its_children_init_only():
    """Packages' __init__ files stay thin: the sim part packages import nothing of their own children."""
    for part in ("physics", "sensor", "truth", "bench"):
        init = ROOT / "sim" / part / "__init__.py"
        tree = ast.parse(init.read_text())
        assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))], init


def test_no_sys_path_edits_in_the_packages():
    offenders = [f"{p.relative_to(ROOT)}" for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
                 if "sys.path" in p.read_text()]
    assert not offenders, offenders


def test_sim_is_split_into_the_bench_parts():
    parts = sorted(p.name for p in (ROOT / "sim").iterdir() if (p / "__init__.py").is_file())
    assert parts == ["bench", "nav", "physics", "sensor", "truth"]
    assert not [p.name for p in (ROOT / "sim").glob("*.py") if p.name != "__init__.py"]  # no flat modules left


def test_route_control_and_the_nav_env_need_no_mujoco():
    g = _import_graph()
    for mod in ("sim.physics.control", "sim.nav.env", "sim.nav.planner"):
        reach = nx.descendants(g, mod) | {mod}
        heavy = [m for m in reach if m in ("sim.physics.robot", "sim.physics.world", "sim.sensor.lidar")]
        assert not heavy, f"{mod} reaches {heavy}"
        for m in reach:
            assert "import mujoco" not in _modules()[m].read_text(), f"{mod} -> {m} imports mujoco"

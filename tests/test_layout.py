"""The package layout holds: concept folders in layers, no import pointing upwards, no private
name imported across modules, and every public name importable where users find it.

The import graph is read from the source with :mod:`ast` (as ``tools/import_graph.py`` does);
nothing is executed for the layer rules.
"""
from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "saf_core"
sys.path.insert(0, str(REPO / "tools"))
import import_graph  # noqa: E402

#: Layers from the bottom (/work/coord/LAYOUT.md): an import may point to a lower layer or
#: inside its own folder; folders sharing a layer (design, simulation) do not import each other.
LAYERS = {
    "_util": 0, "model": 1, "averaging": 2, "resonance": 3, "design": 4, "simulation": 4,
    "orbits": 5, "studies": 6, "plotting": 7, "saf_core": 8, "book": 9, "cli": 9, "__main__": 10,
}
TOP_LEVEL_MODULES = {"__init__.py", "__main__.py", "cli.py", "plotting.py"}

#: ``saf_core.__all__`` before the package was laid out by concept (issue #17): every name
#: stays importable as ``saf_core.X``.
PUBLIC_BEFORE = [
    "AveragingValidityWarning", "BasinResult", "BasinSettings", "BasinStudy", "Chain",
    "ChainFromQ", "ChainFromQTilde", "CodeStudy", "CriticalPoint", "CriticalPoints",
    "DesignError", "HeavisideForcing", "InitialConditions", "LimitCycleLabeller",
    "LockedCycleLabeller", "LockedState", "MapCellStudy", "MapSettings", "NearResonance",
    "ResonantSlowFlow", "ResonantTrajectory", "SignForcing", "SimulationResult", "SlowFlow",
    "SlowFlowTrajectory", "StabilityMap", "StoreError", "amplitude_bounds", "axial_amplitudes",
    "axial_eigenvalues", "axial_points", "axial_stability", "basin_fractions", "design_for_q",
    "design_for_q_tilde", "find_critical_points", "heaviside_delta_hat", "heaviside_sdof_rhs",
    "label_attractor", "mixed_mode_ratio", "mixed_points", "modal_amplitudes", "near_resonances",
    "out_of_plane_eigenvalue", "planar_saddle_eigenvalue_ratio", "plotting", "q_matrix_from_q",
    "read_map", "read_store", "resonance_clusters", "resonant_stability_code", "saddle_function",
    "sample_initial_conditions", "simulate", "simulated_map", "stability_code",
    "stability_code_from_q", "stability_code_from_q_tilde", "stability_map_q",
    "stability_map_q_tilde", "sweep", "trivial_point", "two_dof_chain",
]

#: Names below the flat API that the notebooks, tests, tools and benchmarks import, at the
#: module that defines them.
SUBMODULE_NAMES = {
    "saf_core.averaging.critical": ["PLANE_LETTERS", "planar_saddle_eigenvalue_ratio"],
    "saf_core.averaging.slowflow": ["general_path", "heaviside_average", "sign_average",
                                    "sign_average_two_modes"],
    "saf_core.averaging.maps": ["q_matrix_from_q"],
    "saf_core.design.kernel": ["modal_log_derivatives"],
    "saf_core.design.search": ["SCREEN_MODES", "DEFAULT_SCREEN", "DesignError"],
    "saf_core.design.targets": ["DEFAULT_FREE_MAX", "design_for_q", "design_for_q_tilde"],
    "saf_core.resonance.screen": ["locking_screen", "LOCKING_SCAN", "stability_code"],
    "saf_core.resonance.two_dof": ["one_to_one_boundary", "weakest_locked_state", "two_dof_chain"],
    "saf_core.simulation.basins": ["slowest_decay_time", "basin_fractions"],
    "saf_core.simulation.labellers": ["forced_levels"],
    "saf_core.simulation.simulate": ["divergence_bounds", "simulate"],
    "saf_core.simulation.switched": ["build_switched_system", "switched_system"],
    "saf_core.studies.amplitudes": ["simulated_amplitudes"],
    "saf_core.studies.simulated_maps": ["CI_GRID", "DRIFT", "NEAR_RESONANCE", "SLOW_EFOLDS",
                                        "agreement_summary", "cell_centres", "cell_chain",
                                        "coarse_map", "prediction_boundaries", "resimulate",
                                        "resonance_margin", "settings_path"],
    "saf_core.studies.sweeps": ["sweep", "write_store"],
    "saf_core._util.disk_cache": ["DiskCache", "cache_root", "source_fingerprint"],
}


def layer_of(module: str) -> str:
    """The layer key of a dotted module name (``saf_core`` itself is the flat API)."""
    parts = module.split(".")
    if len(parts) == 1:
        return "saf_core"
    return parts[1].removesuffix(".py")


def module_files():
    return [p for p in sorted(PACKAGE.rglob("*.py")) if "__pycache__" not in p.parts]


def test_the_package_root_holds_only_the_api_the_plotting_and_the_cli():
    # no compatibility shims left at the old flat paths (saf_core/resonant.py, ...)
    assert {p.name for p in PACKAGE.glob("*.py")} == TOP_LEVEL_MODULES
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders <= set(LAYERS), folders - set(LAYERS)


def test_every_folder_is_a_package():
    for folder in {p.parent for p in module_files()}:
        assert (folder / "__init__.py").exists(), folder


EDGES = import_graph.graph(PACKAGE)


def upward_edges(edges) -> list[str]:
    """Imports that point to a higher layer or sideways into another folder of the same layer."""
    found = []
    for module, deps in edges.items():
        if module == "saf_core":
            continue          # the flat API re-exports from every folder
        here = layer_of(module)
        if here not in LAYERS:
            found.append(f"{module}: folder not in the layer table")
            continue
        found += [f"{module} imports {target}" for target in deps
                  if layer_of(target) != here and LAYERS[layer_of(target)] >= LAYERS[here]]
    return found


def test_no_import_points_upwards():
    assert not upward_edges(EDGES), "\n".join(upward_edges(EDGES))


def test_the_layer_check_sees_an_upward_or_sideways_import():
    assert upward_edges({"saf_core.averaging.critical": {"saf_core.resonance.flow": True}})
    assert upward_edges({"saf_core.design.search": {"saf_core.simulation.simulate": False}})
    assert not upward_edges({"saf_core.design.search": {"saf_core.resonance.screen": True}})


def test_model_and_averaging_keep_to_themselves():
    # spelled out as issue #17 states them (implied by the layers, kept as a readable check)
    for module, deps in EDGES.items():
        folder = layer_of(module)
        if folder == "model":
            assert all(layer_of(d) in ("_util", "model") for d in deps), (module, deps)
        if folder == "averaging":
            assert not any(layer_of(d) == "simulation" for d in deps), (module, deps)


def test_nothing_imports_the_book_or_the_cli():
    for module, deps in EDGES.items():
        for target in deps:
            if layer_of(target) == "book":
                assert layer_of(module) == "book", f"{module} imports {target}"
            if layer_of(target) == "cli":
                assert module == "saf_core.__main__", f"{module} imports {target}"


def _private_imports(path: Path, repo: Path = REPO):
    """``from X import _name`` where ``_name`` is not a module of the package."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = ".".join(path.relative_to(repo).with_suffix("").parts[:-1])
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        base = node.module or ""
        if node.level:
            anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
            base = ".".join(anchor + ([base] if base else []))
        if not base.startswith("saf_core"):
            continue
        folder = repo.joinpath(*base.split("."))
        for alias in node.names:
            is_module = (folder / f"{alias.name}.py").exists() or (folder / alias.name).is_dir()
            if alias.name.startswith("_") and not is_module:
                yield f"{path.relative_to(repo)}:{node.lineno} imports {alias.name} from {base}"


def test_no_private_name_is_imported_across_modules():
    found = [hit for path in module_files() for hit in _private_imports(path)]
    assert not found, "\n".join(found)


def test_the_private_check_sees_a_private_import(tmp_path):
    # the check above must be able to fail: a module importing a private function, while a
    # private module (a folder's own plumbing) may be imported by name
    folder = tmp_path / "saf_core" / "model"
    folder.mkdir(parents=True)
    (folder / "_plumbing.py").write_text("")
    probe = folder / "probe.py"
    probe.write_text("from .chain import _not_public\nfrom . import _plumbing\n")
    assert [hit.split()[-3] for hit in _private_imports(probe, tmp_path)] == ["_not_public"]


def test_the_flat_api_keeps_every_name_it_had():
    import saf_core

    missing = [name for name in PUBLIC_BEFORE if not hasattr(saf_core, name)]
    assert not missing
    assert set(PUBLIC_BEFORE) <= set(saf_core.__all__)


@pytest.mark.parametrize("module", sorted(SUBMODULE_NAMES))
def test_submodule_names_used_by_notebooks_tests_and_tools(module):
    mod = importlib.import_module(module)
    missing = [name for name in SUBMODULE_NAMES[module] if not hasattr(mod, name)]
    assert not missing, f"{module} lacks {missing}"


def _saf_imports(source: str):
    """``(module, name)`` of every ``from saf_core... import name`` / ``import saf_core...``."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module \
                and node.module.split(".")[0] == "saf_core":
            yield from ((node.module, alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            yield from ((alias.name, None) for alias in node.names
                        if alias.name.split(".")[0] == "saf_core")


def _repository_sources():
    import json

    for folder in ("tests", "tools", "benchmarks"):
        for path in sorted((REPO / folder).rglob("*.py")):
            yield path.relative_to(REPO), path.read_text()
    for path in sorted((REPO / "book").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        code = ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]
        # IPython magics are not Python
        yield path.relative_to(REPO), "\n".join(
            line for cell in code for line in cell.splitlines() if not line.lstrip().startswith(("%", "!")))


def test_every_saf_core_import_of_the_repository_resolves():
    # the tests, tools, benchmarks and notebooks name only paths that exist (an old flat path
    # such as saf_core.resonant or saf_core._bessel_average fails here, not in a notebook run)
    bad = []
    for where, source in _repository_sources():
        for module, name in _saf_imports(source):
            try:
                mod = importlib.import_module(module)
                if name is not None and not hasattr(mod, name):
                    importlib.import_module(f"{module}.{name}")
            except ImportError as exc:
                bad.append(f"{where}: {module} {name or ''} ({exc})")
    assert not bad, "\n".join(bad)

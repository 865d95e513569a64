"""The code reads as a contract: the public entry points' docstrings (numpydoc sections, Examples that run),
``__all__`` in every module, the plant's ``repr``, and one definition per formula.

Check: interface — the docstring Examples are run by :mod:`doctest` (each asserts a relation against an
independent number: the paper's f(θ), a central difference of two steady states, the native rest state
against the FMU run by fmpy, oil conservation); ``__all__`` is compared with the names each module's
source defines (read with :mod:`ast`, a second reading of the module, not its own list).
"""

from __future__ import annotations

import ast
import doctest
import importlib
import pathlib
import re
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: folder in the repository -> import name (pyproject.toml's package-dir)
PACKAGES = {"hydrogrip": "hydrogrip", "dynamics": "hydrogrip.dynamics", "controllers": "hydrogrip.controllers",
            "fmu": "hydrogrip.fmu"}
#: modules exempt from the __all__ check (none: every module declares one)
NO_ALL_YET: set = set()

#: entry point -> (module, attribute path, the least number of doctest examples it carries)
ENTRY_POINTS = {
    "PlantModel": ("hydrogrip.dynamics.plant", "PlantModel", 4),
    "operating_point": ("hydrogrip.dynamics.plant", "PlantModel.operating_point", 6),
    "rest_state": ("hydrogrip.dynamics.plant", "PlantModel.rest_state", 4),
    "linearize": ("hydrogrip.controllers.linearize", "linearize", 6),
    "simulate": ("hydrogrip.dynamics.simulate", "simulate", 6),
    "run_closed_loop": ("hydrogrip.controllers.loop", "run_closed_loop", 6),
    "plant_spec": ("hydrogrip.fmu.spec", "plant_spec", 4),
    "export_fmu": ("hydrogrip.fmu.export", "export_fmu", 5),
    "scenes.run": ("hydrogrip.scenes", "run", 3),
}


def _modules():
    for folder, pkg in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield rel, ".".join([pkg] + parts), path


def _resolve(module: str, attr: str):
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize("name", sorted(ENTRY_POINTS))
def test_entry_point_docstring_has_the_numpydoc_sections(name):
    """Check: interface — Parameters, Returns, Raises and Examples sections in numpydoc form."""
    module, attr, _ = ENTRY_POINTS[name]
    doc = _resolve(module, attr).__doc__ or ""
    sections = ["Parameters", "Raises", "Examples"] + ([] if name == "PlantModel" else ["Returns"])
    for section in sections:
        assert re.search(rf"^\s*{section}\n\s*-{{{len(section)}}}\n", doc, re.M), f"{name}: no {section} section"
    assert ">>> " in doc.split("Examples")[1], f"{name}: the Examples section has no example"


@pytest.mark.parametrize("name", sorted(ENTRY_POINTS))
def test_entry_point_examples_run(name, monkeypatch):
    """Each entry point's Examples, run by doctest: every example passes and there are as many as written.

    Check: interface — the docstrings' examples run (each compares with an independent number, named beside it).
    """
    module, attr, least = ENTRY_POINTS[name]
    monkeypatch.setenv("HYDROGRIP_FMU_OPT", "-O0")      # the export example's gcc build: as the FMU tests
    obj = _resolve(module, attr)
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder(recurse=False)
    tests = finder.find(obj, f"{module}.{attr}", module=mod, globs=dict(vars(mod)))
    assert tests and tests[0].examples, f"{name}: no examples found"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for t in tests:
        runner.run(t)
    res = runner.summarize(verbose=False)
    assert res.failed == 0
    assert res.attempted >= least


def test_a_failing_example_is_reported_by_the_same_runner():
    """Check: interface — the runner above does fail: an example whose printed value is wrong counts as one."""
    t = doctest.DocTestParser().get_doctest(">>> 1 + 1\n3\n", {}, "wrong", "wrong.py", 0)
    runner = doctest.DocTestRunner()
    runner.run(t, out=lambda s: None)
    assert runner.summarize(verbose=False).failed == 1


def _defined_public_names(tree: ast.Module) -> list[str]:
    """Top-level functions, classes and assigned names of a module's source not starting with '_'."""
    imported = {(a.asname or a.name).split(".")[0] for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))
                for a in n.names}
    names = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(node.name)
        elif isinstance(node, ast.Assign):
            names += [t.id for t in node.targets if isinstance(t, ast.Name)]
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.append(node.target.id)
    return [n for n in names if not n.startswith("_") and n not in imported]


@pytest.mark.parametrize("rel,module,path", list(_modules()), ids=[m[0] for m in _modules()])
def test_every_module_declares_all_and_its_names_exist(rel, module, path):
    """Check: interface — ``__all__`` exists, names what the module has, and lists every public definition."""
    if rel in NO_ALL_YET:
        pytest.skip(f"{rel}: owned by another branch of issue #25")
    mod = importlib.import_module(module)
    assert hasattr(mod, "__all__"), f"{rel} has no __all__"
    names = list(mod.__all__)
    assert len(names) == len(set(names)), f"{rel}: __all__ lists a name twice"
    missing = [n for n in names if not hasattr(mod, n)]
    assert not missing, f"{rel}: __all__ names {missing}, which the module does not have"
    unlisted = [n for n in _defined_public_names(ast.parse(path.read_text(encoding="utf-8")))
                if n not in names and not isinstance(getattr(mod, n, None), types.ModuleType)]  # a lazy import
    assert not unlisted, f"{rel}: public names defined there but not in __all__: {unlisted}"


def test_the_all_check_fails_on_a_stale_list(tmp_path):
    """Check: interface — the reading above catches a definition missing from __all__ (a module written here)."""
    src = '__all__ = ["a"]\n\ndef a():\n    pass\n\ndef b():\n    pass\n\n_c = 1\n'
    assert [n for n in _defined_public_names(ast.parse(src)) if n not in ["a"]] == ["b"]


def test_plant_repr_names_every_level_and_counts():
    """Check: interface — the repr against the model's own lists, counted here; another rung gives another repr."""
    from hydrogrip.dynamics.plant import COMPONENT_LEVELS, Fidelity, PlantModel

    m = PlantModel(Fidelity.named("minimal", object="none"))
    r = repr(m)
    for comp in COMPONENT_LEVELS:
        assert f"{comp}={getattr(m.fidelity, comp)}" in r
    counts = dict((k, int(v)) for v, k in re.findall(r"(\d+) (states|inputs|outputs|parameters)", r))
    assert counts == {"states": len(m.state_names), "inputs": len(m.input_names), "outputs": len(m.output_names),
                      "parameters": len(m.param_names)}
    assert counts["states"] == 3                    # θ, the reservoir's oil, the motor speed
    std = repr(PlantModel(Fidelity.named("standard", object="none")))
    assert std != r and "fingers=lumped" in std and "6 states" in std


def _package_sources():
    for rel, _, path in _modules():
        yield rel, path.read_text(encoding="utf-8")


def _code_lines(text: str):
    """Source lines without comments and docstrings (an expression statement that is a string)."""
    tree = ast.parse(text)
    doc_lines = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            doc_lines.update(range(node.lineno, node.end_lineno + 1))
    for i, line in enumerate(text.splitlines(), 1):
        if i not in doc_lines:
            yield i, line.split("#", 1)[0]


@pytest.mark.parametrize("pattern,home,what", [
    (r"\bdef softplus\b|log1p\(\s*ca\.exp\(", "dynamics/components/limits.py", "softplus"),
    (r"\bmu(_f)?\s*\*\s*[\w.\[\]\"']*F", "dynamics/static_model.py", "the friction margin μ_f F_n ± F_t"),
    (r"\bV0\s*-.*(finger_area|finger_volume|\*\*\s*2|bend)", "dynamics/static_model.py",
     "the reservoir volume V0 − n a² π d θ"),
])
def test_each_formula_is_written_once(pattern, home, what):
    """Check: interface — a scan of the package's code lines (comments and docstrings left out): the formula
    appears in its one home only. The ball body's pad margins (dynamics/components/ball.py) are left to its owner."""
    hits = [(rel, i) for rel, text in _package_sources() if rel != "dynamics/components/ball.py"
            for i, line in _code_lines(text) if re.search(pattern, line)]
    assert {rel for rel, _ in hits} == {home}, f"{what} written in {hits}"

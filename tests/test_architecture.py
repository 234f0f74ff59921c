"""Packages depend downward only: ``hyperloop_env`` <- ``baselines`` <- ``agents``.

``hyperloop_env`` imports neither ``baselines`` nor ``agents`` (what it needs from above,
a controller by name or a model loader, it asks :mod:`hyperloop_env.plugins` for);
``baselines`` imports only ``hyperloop_env``. Checked twice: by importing every module in
a fresh interpreter and looking at ``sys.modules``, and by reading every source file's
import statements (including those inside functions, which an import alone never runs).
"""

import ast
import shutil
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: package -> the packages above it, which it must not import
FORBIDDEN = {"hyperloop_env": ("baselines", "agents"), "baselines": ("agents",)}

_IMPORT_ALL = r"""
import importlib, json, pkgutil, sys

package = sys.argv[1]
forbidden = tuple(sys.argv[2:])

def fail(name):
    raise ImportError(f"cannot walk {name}")

root = importlib.import_module(package)
imported = [package]
for info in pkgutil.walk_packages(root.__path__, package + ".", onerror=fail):
    if info.name.rsplit(".", 1)[-1] == "__main__":
        continue
    importlib.import_module(info.name)
    imported.append(info.name)
loaded = sorted(m for m in sys.modules if m in forbidden or m.startswith(tuple(f + "." for f in forbidden)))
print(json.dumps({"imported": imported, "loaded": loaded}))
"""


def _import_everything(package: str) -> dict:
    res = subprocess.run([sys.executable, "-c", _IMPORT_ALL, package, *FORBIDDEN[package]], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_importing_every_hyperloop_env_module_loads_no_upper_layer():
    res = _import_everything("hyperloop_env")
    assert "hyperloop_env.reproduce.writer" in res["imported"]  # the walk reaches the subpackages
    assert "hyperloop_env.model.compensators" in res["imported"]
    assert res["loaded"] == [], f"importing hyperloop_env's modules loaded {res['loaded']}"


def test_importing_every_baselines_module_loads_no_agents():
    res = _import_everything("baselines")
    assert "baselines.design" in res["imported"]
    assert res["loaded"] == [], f"importing baselines' modules loaded {res['loaded']}"


def _upward_imports(path: Path, forbidden: tuple) -> list:
    """``file:line: statement`` for each import of a forbidden package, anywhere in the file."""

    def bad(module):
        return module is not None and module.split(".")[0] in forbidden

    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names if bad(a.name)]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module] if node.level == 0 and bad(node.module) else []
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) in ("import_module", "__import__")):
            names = [node.args[0].value] if bad(node.args[0].value) else []  # importlib.import_module("baselines")
        else:
            continue
        out += [f"{path.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}" for _ in names[:1]]
    return out


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_upward_import_statements(package):
    files = sorted((ROOT / package).rglob("*.py"))
    assert files
    offenders = [line for f in files for line in _upward_imports(f, FORBIDDEN[package])]
    assert offenders == [], f"{package} imports {'/'.join(FORBIDDEN[package])}:\n" + "\n".join(offenders)


PACKAGES = ("hyperloop_env", "baselines", "agents")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _project_modules() -> dict:
    files = [f for p in PACKAGES for f in sorted((ROOT / p).rglob("*.py"))] + [ROOT / "train.py"]
    return {_module_name(f): f for f in files}


def test_the_import_layers_declared_in_pyproject_hold():
    """The import-linter contracts ([tool.importlinter] in pyproject.toml): no import circle, no upward import."""
    lint = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(lint).exists():
        pytest.skip("import-linter is not installed (pip install -e '.[test]')")
    res = subprocess.run([lint], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 broken" in res.stdout


def test_no_module_imports_a_private_name_of_another():
    """A helper two modules need is public and documented (STYLE.md); ``from x import _name`` across modules is not."""
    modules = _project_modules()
    offenders = []
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            base = node.module
            if node.level:
                parts = name.split(".")[: len(name.split(".")) - node.level + (1 if is_pkg else 0)]
                base = ".".join(parts + ([node.module] if node.module else []))
            if not base or base.split(".")[0] not in PACKAGES:
                continue
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__") and f"{base}.{a.name}" not in modules:
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}: from {base} import {a.name}")
    assert offenders == [], "private names imported across modules:\n" + "\n".join(offenders)


def test_every_module_says_what_it_is_for():
    """Each module opens with a docstring whose first line says what it is for."""
    missing = [str(p.relative_to(ROOT)) for p in _project_modules().values()
               if not (ast.get_docstring(ast.parse(p.read_text(encoding="utf-8"))) or "").strip()]
    assert missing == [], f"modules without an opening docstring: {missing}"


def test_no_two_modules_of_a_package_have_names_a_newcomer_confuses():
    """No module name is a prefix of a sibling's (``bench`` / ``benchmark``), nor ``x`` beside ``physics_x``."""
    by_dir: dict = {}
    for p in _project_modules().values():
        if p.name != "__init__.py":
            by_dir.setdefault(p.parent, []).append(p.stem)
    for d, names in by_dir.items():
        for a in names:
            for b in names:
                if a != b and (b.startswith(a) and not a.startswith("_") or b.endswith("_" + a)):
                    pytest.fail(f"{d.relative_to(ROOT)}: modules {a!r} and {b!r} have names a newcomer confuses")

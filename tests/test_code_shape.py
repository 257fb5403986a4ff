"""The code's shape as a test: no module over 500 lines, no function over 80 except the compiled
kernels' inner loops, and compiled code above ``models`` inlines compiled functions only from
``models`` (whose sources key the kernel cache, :data:`models.compiled.SOURCE_DIGEST`) or from its
own file (which numba's own cache check covers)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("models", "measurements", "od")
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _sources():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            yield path, path.read_text()


def _compiled(fn) -> bool:
    return any((isinstance(d, ast.Name) and d.id == "kernel_jit") or
               (isinstance(d, ast.Attribute) and d.attr == "kernel_jit") for d in fn.decorator_list)


def test_no_module_over_the_line_limit():
    long = [f"{p.relative_to(ROOT)}: {len(text.splitlines())} lines" for p, text in _sources()
            if len(text.splitlines()) > MAX_MODULE_LINES]
    assert not long, "\n".join(long)


def test_no_function_over_the_line_limit_except_compiled_kernels():
    long = []
    for p, text in _sources():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _compiled(node):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert not long, "\n".join(long)


def _compiled_names(module_path: Path) -> set[str]:
    tree = ast.parse(module_path.read_text())
    return {n.name for n in tree.body if isinstance(n, ast.FunctionDef) and _compiled(n)}


def test_compiled_code_above_models_inlines_only_models_or_its_own_file():
    bad = []
    for p, text in _sources():
        rel = p.relative_to(ROOT)
        if rel.parts[0] == "models" or "kernel_jit" not in text:
            continue
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level == 0 and (node.module or "").split(".")[0] == "models":
                continue
            # a project module other than models: it must not hold compiled functions this file calls
            if node.level:
                base = p.parent
                for _ in range(node.level - 1):
                    base = base.parent
                target = base.joinpath(*(node.module or "").split(".")) if node.module else base
            elif (node.module or "").split(".")[0] in PACKAGES:
                target = ROOT.joinpath(*node.module.split("."))
            else:
                continue
            path = target.with_suffix(".py") if target.with_suffix(".py").exists() else target / "__init__.py"
            if path.exists() and _compiled_names(path) & {a.name for a in node.names}:
                bad.append(f"{rel}:{node.lineno} takes compiled functions from {path.relative_to(ROOT)}")
    assert not bad, "\n".join(bad)


def test_the_kernel_cache_digest_covers_every_compiled_module_of_models():
    import models.compiled as mc
    compiled = [p for p in (ROOT / "models").rglob("*.py") if _compiled_names(p)]
    assert compiled and mc._PACKAGES == ("models",)
    # and the compiled modules above models are the drag-free loop alone, named in the docstring
    above = [p.relative_to(ROOT).as_posix() for pkg in ("measurements", "od") for p in (ROOT / pkg).rglob("*.py")
             if _compiled_names(p)]
    assert above == ["od/apps/dragfree/dynamics.py"]

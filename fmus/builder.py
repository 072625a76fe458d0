"""Build the subsystem FMUs (``cosim build``) and keep them up to date (``ensure_built``).

For each FMU (see :mod:`mr_cosim.fmus.registry`) the builder

1. collects the project modules the slave imports (everything under ``mr_cosim``; an ``ast``
   scan, transitive) and the shipped data files it needs;
2. hashes them together with pythonfmu's version, the Python version, the C shim and the
   builder's own sources; an FMU whose hash is unchanged is not rebuilt;
3. **vendors** them, with pythonfmu itself, into one package with a unique name
   ``mrcosim_<name>_<hash10>`` that mirrors the ``mr_cosim`` namespace (absolute imports of
   ``mr_cosim`` and ``pythonfmu`` are rewritten to it), and writes a one-line slave module
   ``mrcosim_<name>_<hash10>_slave.py``.  pythonfmu imports the slave module by name and puts
   every FMU's ``resources`` folder first on the shared ``sys.path``, so two FMUs that both
   contain ``slave.py`` or the same package would resolve to whichever loaded first
   (pythonfmu issue #228).  Unique names make several of our FMUs — and two builds of the
   same FMU — coexist in one process;
4. builds with pythonfmu's ``FmuBuilder`` (``canGetAndSetFMUstate``, ``canSerializeFMUstate``,
   variable steps), then post-processes the archive: ``modelDescription.xml`` gets units and a
   complete ``ModelStructure`` (:mod:`mr_cosim.fmus.model_description`), the linux64 binary becomes the
   status shim in front of pythonfmu's library (:mod:`mr_cosim.fmus.native`), and
   ``resources/requirements.txt``, ``resources/data/*`` and ``documentation/index.html`` /
   ``documentation/variables.md`` are added.

``ensure_built(names)`` is the API the orchestrator's ``cosim run`` glue calls: it returns
``{name: Path}`` and builds only what is missing or out of date.
"""

from __future__ import annotations

import ast
import contextlib
import fcntl
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import json
import logging
import os
import re
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pythonfmu

from mr_cosim.fmus.model_description import fix_model_description
from mr_cosim.fmus.registry import FMU_SPECS, FmuSpec, fmu_names, spec
from mr_cosim.fmus.variables import FmuVariable
from mr_cosim.toolchain import cache_dir as user_cache_dir
from mr_cosim.toolchain import find_c_compiler

logger = logging.getLogger(__name__)

#: The installed namespace every project module lives under.
NAMESPACE = "mr_cosim"
DATA_DIR = Path(importlib.util.find_spec(NAMESPACE).submodule_search_locations[0]) / "data"
SHIM_SOURCE = Path(__file__).resolve().parent / "native" / "fmi2_status_shim.c"
DEFAULT_BUILD_DIR = Path("build") / "fmus"
#: Environment variable overriding the default build folder.
BUILD_DIR_ENV = "MRCOSIM_FMU_DIR"
_BUILDER_SOURCES = (Path(__file__).resolve(), Path(__file__).resolve().parent / "model_description.py")
#: Import name -> distribution name for third-party requirements.
_DISTRIBUTIONS = {
    "numpy": "numpy",
    "scipy": "scipy",
    "pandas": "pandas",
    "casadi": "casadi",
    "pyarrow": "pyarrow",
    "pydantic": "pydantic",
    "jsonschema": "jsonschema",
    "platformdirs": "platformdirs",
}


@dataclass(frozen=True)
class BuildResult:
    """Outcome of building (or reusing) one FMU."""

    name: str
    path: Path
    content_hash: str
    rebuilt: bool
    seconds: float
    shim: bool


# --------------------------------------------------------------------------- sources
#: The namespace's top-level packages that may live in folders of their own (package-dir mapping).
_MAPPED = ("components", "fmus", "orchestrator")


@functools.cache
def _package_root(name: str) -> Path | None:
    """Folder of ``mr_cosim`` or one of its mapped subpackages (finding it imports only the
    light namespace root, never the subpackage)."""
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if found is None or not found.submodule_search_locations:
        return None
    return Path(list(found.submodule_search_locations)[0])


def _module_path(module: str) -> Path | None:
    """Source file of project module ``module``, wherever the install put its package; by path,
    without importing it (an import would run every package ``__init__`` on the way)."""
    parts = module.split(".")
    if parts[0] != NAMESPACE:
        return None
    if len(parts) > 1 and parts[1] in _MAPPED:
        root, rest = _package_root(f"{NAMESPACE}.{parts[1]}"), parts[2:]
    else:
        root, rest = _package_root(NAMESPACE), parts[1:]
    if root is None:
        return None
    base = root.joinpath(*rest)
    if base.with_suffix(".py").is_file() and rest:
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _imports_of(path: Path, module: str) -> tuple[set[str], set[str]]:
    """(project modules, third-party top-level names) imported anywhere in ``path``."""
    st = path.stat()
    project, third = _imports_cached(str(path), module, st.st_mtime_ns, st.st_size)
    return set(project), set(third)


@functools.lru_cache(maxsize=1024)
def _imports_cached(path_s: str, module: str, mtime_ns: int, size: int) -> tuple[frozenset[str], frozenset[str]]:
    """:func:`_imports_of`, resolved once per file version and process (the FMUs share most modules)."""
    project: set[str] = set()
    third: set[str] = set()
    for name in _import_names(path_s, module, mtime_ns, size):
        top = name.split(".")[0]
        if top == NAMESPACE:
            if _module_path(name) is not None:
                project.add(name)
            elif _module_path(name.rpartition(".")[0]) is not None:
                project.add(name.rpartition(".")[0])
        elif top not in sys.stdlib_module_names and top != "pythonfmu" and top != "__future__":
            third.add(top)
    return frozenset(project), frozenset(third)


def _parse_imports(path: Path, module: str) -> list[str]:
    """Every absolute name ``path`` imports (``import a.b``; ``from a import b`` gives ``a`` and ``a.b``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.append(base)
            names.extend(f"{base}.{alias.name}" for alias in node.names)
    return sorted(set(names))


#: The parsed import names of every project file, by path, module, mtime and size, kept on disk
#: between processes (parsing the ~40 sources of the FMUs is most of ``cosim validate --no-init``).
_IMPORT_INDEX_FILE = "import_index_v1.json"
_import_index: dict[str, list[str]] | None = None
_import_index_dirty = False


def _import_names(path_s: str, module: str, mtime_ns: int, size: int) -> list[str]:
    global _import_index, _import_index_dirty
    if _import_index is None:
        try:
            loaded = json.loads((user_cache_dir("build") / _IMPORT_INDEX_FILE).read_text(encoding="utf-8"))
            _import_index = loaded if isinstance(loaded, dict) else {}
        except (OSError, ValueError):
            _import_index = {}
    key = f"{path_s}|{module}|{mtime_ns}|{size}"
    names = _import_index.get(key)
    if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
        names = _parse_imports(Path(path_s), module)
        _import_index = {k: v for k, v in _import_index.items() if not k.startswith(path_s + "|")}
        _import_index[key] = names
        _import_index_dirty = True
    return names


def _save_import_index() -> None:
    """Write the index if it changed, atomically (a concurrent writer's version may win: both are valid)."""
    global _import_index_dirty
    index = _import_index
    if not _import_index_dirty or index is None:
        return
    _import_index_dirty = False
    folder = user_cache_dir("build")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".import_index_", suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(index, fh)
        os.replace(tmp, folder / _IMPORT_INDEX_FILE)
    except OSError:  # a read-only cache only costs the parse next time
        pass


def project_closure(module: str) -> tuple[dict[str, Path], set[str]]:
    """All project modules ``module`` needs (with their package ``__init__``s) and the
    third-party top-level packages they import."""
    found: dict[str, Path] = {}
    third: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in found:
            continue
        path = _module_path(name)
        if path is None:
            raise ModuleNotFoundError(f"project module {name!r} not found in the {NAMESPACE} package")
        found[name] = path
        if name == NAMESPACE:
            continue  # the namespace root (the public API) is not vendored: its imports do not count
        parts = name.split(".")
        for i in range(1, len(parts)):
            todo.append(".".join(parts[:i]))
        project, others = _imports_of(path, name)
        todo.extend(project)
        third |= others
    _save_import_index()
    return found, third


def _data_files(fmu: FmuSpec) -> list[Path]:
    files: set[Path] = set()
    for pattern in fmu.data_globs:
        files.update(p for p in DATA_DIR.glob(pattern) if p.is_file())
    return sorted(files)


def content_hash(fmu: FmuSpec) -> str:
    """SHA-256 over everything that goes into the FMU (sources, data, tool versions)."""
    modules, _ = project_closure(fmu.module)
    h = hashlib.sha256()
    h.update(f"pythonfmu={pythonfmu.__version__};python={sys.version_info[:2]};fmu={fmu}".encode())
    items = [(f"src/{name}", path) for name, path in modules.items() if name != NAMESPACE]
    items += [(f"data/{p.name}", p) for p in _data_files(fmu)]
    items += [(f"tool/{p.name}", p) for p in (*_BUILDER_SOURCES, SHIM_SOURCE) if p.is_file()]
    for label, path in sorted(items):
        h.update(label.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


# --------------------------------------------------------------------------- vendoring
_IMPORT_RE = re.compile(
    r"^(?P<indent>[ \t]*)(?P<kw>from|import)[ \t]+(?P<pkg>mr_cosim|pythonfmu)(?=[ \t.,;]|$)",
    re.MULTILINE,
)


def _vendored(module: str, vendor: str) -> str:
    """``mr_cosim.x.y`` -> ``<vendor>.x.y`` (the vendored package mirrors the namespace)."""
    return vendor + module[len(NAMESPACE) :]


def _rewrite_imports(source: str, vendor: str) -> str:
    def repl(m: re.Match[str]) -> str:
        if m.group("kw") == "import":
            # "import mr_cosim.x" would bind the wrong top-level name; forbid it.
            raise ValueError(
                f"use 'from {m.group('pkg')}... import ...' in FMU sources, not 'import {m.group('pkg')}...'"
            )
        target = vendor if m.group("pkg") == NAMESPACE else f"{vendor}.pythonfmu"
        return f"{m.group('indent')}from {target}"

    return _IMPORT_RE.sub(repl, source)


def _stage(fmu: FmuSpec, vendor: str, staging: Path) -> Path:
    """Write the vendored package and the slave module; return the slave module path."""
    modules, _ = project_closure(fmu.module)
    root = staging / vendor
    root.mkdir(parents=True)
    (root / "__init__.py").write_text(f'"""Vendored sources of the {fmu.name} FMU."""\n')
    for name, path in modules.items():
        if name == NAMESPACE:
            continue  # the vendored root keeps its own __init__ (no public API inside an FMU)
        rel = Path(*name.split(".")[1:])
        target = root / (rel / "__init__.py" if path.name == "__init__.py" else rel.with_suffix(".py"))
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(_rewrite_imports(path.read_text(encoding="utf-8"), vendor), encoding="utf-8")
    pfmu = root / "pythonfmu"
    pfmu.mkdir()
    for src in Path(pythonfmu.__file__).parent.glob("*.py"):
        (pfmu / src.name).write_text(_rewrite_imports(src.read_text(encoding="utf-8"), vendor), encoding="utf-8")
    slave = staging / f"{vendor}_slave.py"
    slave.write_text(
        f'"""pythonfmu entry module of the {fmu.name} FMU (unique name, see fmus/builder.py)."""\n'
        f"from {_vendored(fmu.module, vendor)} import {fmu.class_name}  # noqa: F401\n"
        "\n"
        "# pythonfmu 0.7.0's findClass() re-executes this file in this module's namespace on\n"
        "# every fmi2Instantiate and then Py_DECREFs the *borrowed* module dict once too often.\n"
        "# Each execution adds one reference here, so the dict is never freed (otherwise the\n"
        '# second instantiation fails with "module has no attribute ..." or the process\n'
        "# crashes; pythonfmu issue #228).\n"
        "globals().setdefault('_PYTHONFMU_FINDCLASS_REFS', []).append(globals())\n",
        encoding="utf-8",
    )
    return slave


# --------------------------------------------------------------------------- shim
def compile_shim(cache_dir: Path) -> Path | None:
    """Compile the FMI status shim (cached by source hash); ``None`` without a C compiler."""
    if not sys.platform.startswith("linux"):
        return None
    if not SHIM_SOURCE.is_file():
        logger.warning(
            "status shim source %s is missing (package data not installed): FMUs use pythonfmu's binary directly",
            SHIM_SOURCE,
        )
        return None
    digest = hashlib.sha256(SHIM_SOURCE.read_bytes()).hexdigest()[:16]
    target = cache_dir / f"fmi2_status_shim_{digest}.so"
    if target.is_file():
        return target
    cc = find_c_compiler()
    if cc is None:
        logger.warning(
            "no C compiler found: FMUs use pythonfmu's binary directly, so errors "
            "surface as fmi2Discard from doStep instead of fmi2Error"
        )
        return None
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(f".{os.getpid()}.tmp")
    subprocess.run(
        [cc, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(tmp), str(SHIM_SOURCE), "-ldl", "-lpthread"],
        check=True,
        capture_output=True,
    )
    os.replace(tmp, target)
    return target


# --------------------------------------------------------------------------- documentation
def _doc_rows(variables: Iterable[FmuVariable]) -> list[tuple[str, ...]]:
    rows = []
    for vr, v in enumerate(variables):
        start = "" if v.start is None else repr(v.start)
        rows.append(
            (
                v.name,
                str(vr),
                v.causality,
                v.resolved_variability,
                v.type,
                v.unit if v.type == "Real" else "",
                start,
                ", ".join(v.depends_on),
                v.description,
            )
        )
    return rows


_DOC_HEADER = (
    "name",
    "valueReference",
    "causality",
    "variability",
    "type",
    "unit",
    "start",
    "direct feed-through from",
    "description",
)


def documentation(cls: type, fmu: FmuSpec, requirements: list[str]) -> dict[str, str]:
    """``{filename: text}`` for the FMU's ``documentation/`` folder (markdown + HTML)."""
    import html

    rows = _doc_rows(cls.VARIABLES)
    doc = (cls.__doc__ or "").strip()
    md = [
        f"# {fmu.name} FMU",
        "",
        doc,
        "",
        "## Variables",
        "",
        "| " + " | ".join(_DOC_HEADER) + " |",
        "|" + "---|" * len(_DOC_HEADER),
    ]
    md += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows]
    md += [
        "",
        "Structured names: `a[i]` is element i (1-based) of the array `a`.",
        "",
        "## Host requirements",
        "",
        "Python 3 with:",
        "",
    ] + [f"- `{r}`" for r in requirements]
    md += [
        "",
        "FMU state: canGetAndSetFMUstate and canSerializeFMUstate are true; the state "
        "includes every internal variable.",
        "",
    ]
    table = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>\n" for r in rows)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in _DOC_HEADER)
    reqs = "".join(f"<li><code>{html.escape(r)}</code></li>" for r in requirements)
    page = (
        f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{fmu.name} FMU</title></head>"
        f"<body><h1>{fmu.name} FMU</h1><pre>{html.escape(doc)}</pre><h2>Variables</h2>"
        f"<table border='1'><tr>{head}</tr>\n{table}</table>"
        f"<p>Structured names: <code>a[i]</code> is element i (1-based) of array <code>a</code>.</p>"
        f"<h2>Host requirements</h2><p>Python 3 with:</p><ul>{reqs}</ul></body></html>\n"
    )
    return {"index.html": page, "variables.md": "\n".join(md)}


def requirements_for(third_party: set[str]) -> list[str]:
    """Requirement lines for the third-party packages, with this project's version ranges."""
    try:
        declared = importlib.metadata.requires("mr-cosim") or []
    except importlib.metadata.PackageNotFoundError:
        declared = []
    ranges = {}
    for req in declared:
        if ";" in req:
            continue
        m = re.match(r"^([A-Za-z0-9_.\-]+)\s*(.*)$", req)
        if m:
            ranges[m.group(1).lower()] = req.replace(" ", "")
    lines = []
    for top in sorted(third_party):
        dist = _DISTRIBUTIONS.get(top, top)
        lines.append(ranges.get(dist.lower(), dist))
    return lines


# --------------------------------------------------------------------------- build
@contextlib.contextmanager
def _locked(build_dir: Path) -> Iterator[None]:
    build_dir.mkdir(parents=True, exist_ok=True)
    with open(build_dir / ".build.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def resolve_build_dir(build_dir: str | os.PathLike[str] | None = None) -> Path:
    """Explicit folder, else ``$MRCOSIM_FMU_DIR``, else ``./build/fmus``."""
    if build_dir is not None:
        return Path(build_dir)
    return Path(os.environ.get(BUILD_DIR_ENV, DEFAULT_BUILD_DIR))


def _hash_file(build_dir: Path, name: str) -> Path:
    return build_dir / f"{name}.fmu.sha256"


def _postprocess(
    fmu_path: Path, fmu: FmuSpec, cls: type, shim: Path | None, requirements: list[str], out: Path
) -> None:
    with zipfile.ZipFile(fmu_path) as zin:
        entries = {info.filename: zin.read(info.filename) for info in zin.infolist()}
    entries["modelDescription.xml"] = fix_model_description(entries["modelDescription.xml"], cls.VARIABLES)
    linux_bin = f"binaries/linux64/{fmu.name}.so"
    if shim is not None and linux_bin in entries:
        entries["binaries/linux64/pythonfmu-export.so"] = entries[linux_bin]
        entries[linux_bin] = shim.read_bytes()
    entries["resources/requirements.txt"] = ("\n".join(requirements) + "\n").encode()
    for path in _data_files(fmu):
        entries[f"resources/data/{path.name}"] = path.read_bytes()
    for name, text in documentation(cls, fmu, requirements).items():
        entries[f"documentation/{name}"] = text.encode("utf-8")
    # pythonfmu also copies an un-vendored pythonfmu package; ours is inside the vendor package.
    entries = {k: v for k, v in entries.items() if not k.startswith("resources/pythonfmu/")}
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith((".so", ".dll")) else 0o644) << 16
            zout.writestr(info, entries[name])


def build_fmu(name: str, build_dir: str | os.PathLike[str] | None = None, *, force: bool = False) -> BuildResult:
    """Build FMU ``name`` into ``build_dir`` unless an up-to-date build exists."""
    fmu = spec(name)
    out_dir = resolve_build_dir(build_dir).resolve()
    t0 = time.perf_counter()
    with _locked(out_dir):
        digest = content_hash(fmu)
        target = out_dir / f"{fmu.name}.fmu"
        hash_file = _hash_file(out_dir, fmu.name)
        if not force and target.is_file() and hash_file.is_file() and hash_file.read_text().strip() == digest:
            return BuildResult(fmu.name, target, digest, False, time.perf_counter() - t0, _has_shim(target))
        shim = compile_shim(out_dir / ".shim")
        vendor = f"mrcosim_{fmu.name.lower()}_{digest[:10]}"
        _, third = project_closure(fmu.module)
        requirements = requirements_for(third)
        with tempfile.TemporaryDirectory(prefix=f"mrcosim_build_{fmu.name}_") as tmp:
            staging = Path(tmp) / "staging"
            staging.mkdir()
            slave = _stage(fmu, vendor, staging)
            sys.path.insert(0, str(staging))
            try:
                cls = getattr(importlib.import_module(_vendored(fmu.module, vendor)), fmu.class_name)
                # The vendored builder checks subclasses of the *vendored* Fmi2Slave; point its
                # HERE at the installed package for the binaries.
                vendored_builder = importlib.import_module(f"{vendor}.pythonfmu.builder")
                vendored_builder.HERE = Path(pythonfmu.__file__).resolve().parent
                raw = vendored_builder.FmuBuilder.build_FMU(
                    slave,
                    dest=Path(tmp) / "raw",
                    project_files=[staging / vendor],
                    needsExecutionTool="true",
                    canHandleVariableCommunicationStepSize="true",
                    canGetAndSetFMUstate="true",
                    canSerializeFMUstate="true",
                    canBeInstantiatedOnlyOncePerProcess="false",
                )
                partial = out_dir / f".{fmu.name}.fmu.{os.getpid()}.tmp"
                _postprocess(Path(raw), fmu, cls, shim, requirements, partial)
            finally:
                with contextlib.suppress(ValueError):
                    sys.path.remove(str(staging))
                for mod in [m for m in sys.modules if m == vendor or m.startswith(vendor + ".") or m == slave.stem]:
                    del sys.modules[mod]
        os.replace(partial, target)
        hash_file.write_text(digest + "\n")
        return BuildResult(fmu.name, target, digest, True, time.perf_counter() - t0, shim is not None)


def _has_shim(path: Path) -> bool:
    with zipfile.ZipFile(path) as z:
        return "binaries/linux64/pythonfmu-export.so" in z.namelist()


def ensure_built(
    names: Iterable[str] | None = None, build_dir: str | os.PathLike[str] | None = None, *, force: bool = False
) -> dict[str, Path]:
    """Build (if needed) the FMUs ``names`` (default: all available) and return their paths."""
    selected = list(names) if names is not None else list(fmu_names())
    return {n: build_fmu(n, build_dir, force=force).path for n in selected}


def build_all(
    names: Iterable[str] | None = None, build_dir: str | os.PathLike[str] | None = None, *, force: bool = False
) -> list[BuildResult]:
    """Like :func:`ensure_built` but returns the :class:`BuildResult` of each FMU."""
    selected = list(names) if names is not None else list(fmu_names())
    return [build_fmu(n, build_dir, force=force) for n in selected]


def slave_class(name: str) -> type:
    """The (un-vendored) slave class of FMU ``name``, for in-process tests and docs."""
    fmu = spec(name)
    return getattr(importlib.import_module(fmu.module), fmu.class_name)


__all__ = [
    "BuildResult",
    "FMU_SPECS",
    "build_all",
    "build_fmu",
    "compile_shim",
    "content_hash",
    "documentation",
    "ensure_built",
    "project_closure",
    "resolve_build_dir",
    "slave_class",
]

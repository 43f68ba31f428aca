"""The language installs and runs without the robot (issue 24).

A fresh virtual environment (no system site-packages) gets the package built
from this tree and its own dependencies only (lark, prompt_toolkit, pygments),
and ``trc check``, ``trc run --percepts`` and ``trc repl`` work there while
PyBullet, numpy and OpenCV are not importable; ``--world pybullet`` says what
to install. The install works offline: the dependencies' wheels are packed
from the distributions installed in the running environment, and pip
installs with ``--no-index`` from them. Building trlang's own wheel is pip's
ordinary isolated build (its build backend comes from the index pip is
configured with, as for ``pip install -e .``). About 20 s; the same on the
other Pythons found on this machine (3.10, 3.12, 3.13) under ``-m slow``.

Also here, without a venv: nothing in ``trlang/`` imports ``robot``.
"""

from __future__ import annotations

import ast
import base64
import hashlib
import os
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROGRAMS = ROOT / "programs"
ROBOT_MODULES = ("pybullet", "numpy", "cv2")


# ---------------------------------------------------------------- trlang never imports robot


def _imports_of(path: Path) -> list[tuple[int, str]]:
    """The modules a source file imports (statements, and import_module / __import__
    of a literal name), with their lines."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
        elif isinstance(node, ast.Call) and node.args:
            name = getattr(node.func, "attr", getattr(node.func, "id", None))
            arg = node.args[0]
            if name in ("import_module", "__import__") and isinstance(arg, ast.Constant):
                found.append((node.lineno, str(arg.value)))
    return found


def test_trlang_never_imports_robot() -> None:
    """The worlds are found through the ``trlang.worlds`` entry points: the
    language imports none of its backends."""
    sources = sorted((ROOT / "trlang").rglob("*.py"))
    assert len(sources) > 10
    bad = [
        f"{path.relative_to(ROOT)}:{line}: {module}"
        for path in sources
        for line, module in _imports_of(path)
        if module == "robot" or module.startswith("robot.")
    ]
    assert bad == []
    for path in sources:  # (and no text an import could hide in)
        text = path.read_text(encoding="utf-8")
        assert "import robot" not in text and "from robot" not in text, path


def test_the_robot_worlds_are_entry_points() -> None:
    from trlang.worlds import GROUP, find_world, world_names

    assert {"symbolic", "pybullet"} <= set(world_names())
    worlds = {ep.name: ep.value for ep in metadata.entry_points(group=GROUP)}
    assert worlds["symbolic"] == "robot.worlds:SYMBOLIC"
    assert find_world("symbolic").name == "symbolic"


# ---------------------------------------------------------------- the bare install


def _requirement(text: str):
    try:
        from packaging.requirements import Requirement
    except ImportError:  # (pip always has it)
        from pip._vendor.packaging.requirements import Requirement
    return Requirement(text)


def _needed(requires: list[str] | None) -> list[str]:
    """The names of the requirements that apply without extras, here."""
    names = []
    for text in requires or []:
        req = _requirement(text)
        if req.marker is None or req.marker.evaluate({"extra": ""}):
            names.append(req.name)
    return names


def _wheel_requirements(wheel: Path) -> list[str]:
    with zipfile.ZipFile(wheel) as z:
        name = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        text = z.read(name).decode("utf-8")
    return [
        line.split(":", 1)[1].strip()
        for line in text.splitlines()
        if line.startswith("Requires-Dist:")
    ]


def _record_hash(data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=")
    return "sha256=" + digest.decode("ascii")


def wheel_from_installed(name: str, dest: Path) -> Path:
    """A wheel of the pure-Python distribution ``name`` as installed here: its
    files (from its RECORD) but the byte code, the scripts pip writes again and
    the installer's own files."""
    dist = metadata.distribution(name)
    wheel_meta = dist.read_text("WHEEL") or ""
    if dist.files is None or "Root-Is-Purelib: true" not in wheel_meta:
        raise RuntimeError(f"{name} is not an installed pure-Python wheel")
    info = next(f.parts[0] for f in dist.files if f.parts[0].endswith(".dist-info"))
    skip = {f"{info}/{n}" for n in ("RECORD", "INSTALLER", "REQUESTED", "direct_url.json")}
    stem = f"{dist.metadata['Name'].replace('-', '_')}-{dist.version}"
    path = dest / f"{stem}-py3-none-any.whl"
    record = []
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for f in dist.files:
            arc = f.as_posix()
            if arc.startswith("..") or "__pycache__" in f.parts or arc.endswith(".pyc"):
                continue
            if arc in skip:
                continue
            data = Path(f.locate()).read_bytes()
            z.writestr(arc, data)
            record.append(f"{arc},{_record_hash(data)},{len(data)}")
        record.append(f"{info}/RECORD,,")
        z.writestr(f"{info}/RECORD", "\n".join(record) + "\n")
    return path


def dependency_wheels(requires: list[str], dest: Path) -> list[str]:
    """Wheels of ``requires`` and what they need, from this environment; their names."""
    todo, done = _needed(requires), []
    while todo:
        name = todo.pop()
        if metadata.distribution(name).metadata["Name"] in done:
            continue
        wheel_from_installed(name, dest)
        done.append(metadata.distribution(name).metadata["Name"])
        todo += _needed(metadata.distribution(name).requires)
    return done


def _clean_env(**extra: str) -> dict[str, str]:
    """The environment without what points Python or pip elsewhere (``PYTHONPATH``,
    pip's configuration: its indexes, constraints)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PIP_"))}
    env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_CONFIG_FILE=os.devnull, **extra)
    return env


def build_trlang_wheel(dest: Path, work: Path) -> Path:
    """``pip wheel`` of a copy of this tree (the build writes into its tree)."""
    src = work / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("trlang", "robot"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dest), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    (wheel,) = dest.glob("trlang-*.whl")
    return wheel


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """trlang's wheel and its dependencies', all a bare install needs."""
    work = tmp_path_factory.mktemp("packaging")
    dest = work / "wheels"
    dest.mkdir()
    wheel = build_trlang_wheel(dest, work)
    requires = _wheel_requirements(wheel)
    names = dependency_wheels(requires, dest)
    assert {"lark", "prompt_toolkit", "pygments"} <= {n.lower().replace("-", "_") for n in names}
    return dest


def bare_venv(python: str, wheels: Path, where: Path) -> Path:
    """A fresh venv of ``python`` with trlang installed from ``wheels`` and
    nothing else; its ``bin`` directory."""
    import pip

    venv = where / "venv"
    # (pip 22.3 and later installs into another environment: --python; else the venv's own)
    own_pip = tuple(int(n) for n in pip.__version__.split(".")[:2]) < (22, 3)
    make = [python, "-m", "venv", str(venv)] + ([] if own_pip else ["--without-pip"])
    subprocess.run(make, check=True, timeout=300)
    bin_dir = venv / ("Scripts" if os.name == "nt" else "bin")
    target = str(bin_dir / "python")
    install = (
        [target, "-m", "pip"] if own_pip else [sys.executable, "-m", "pip", "--python", target]
    )
    # offline, from the wheels alone, configured by nothing else; trlang's own
    # requirements decide what else is installed
    install += ["install", "-q", "--no-index", "--find-links", str(wheels), "--no-cache-dir"]
    done = subprocess.run(
        [*install, "trlang"], capture_output=True, text=True, env=_clean_env(), timeout=300
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return bin_dir


def in_venv(bin_dir: Path, *cmd: str, stdin: str = "", cwd: Path) -> subprocess.CompletedProcess:
    env = _clean_env(PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
    return subprocess.run(
        [str(bin_dir / cmd[0]), *cmd[1:]],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=cwd,  # (not the repository: its trlang/ would shadow the installed one)
        env=env,
        timeout=120,
    )


def check_bare_install(bin_dir: Path, cwd: Path, version: tuple[int, int]) -> None:
    seeker, script = str(PROGRAMS / "seeker.tr"), str(PROGRAMS / "seeker.jsonl")
    where = in_venv(bin_dir, "python", "-c", "import trlang; print(trlang.__file__)", cwd=cwd)
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(bin_dir.parent), where.stdout
    probe = f"import importlib.util as u; print([m for m in {ROBOT_MODULES!r} if u.find_spec(m)])"
    found = in_venv(bin_dir, "python", "-c", probe, cwd=cwd)
    assert found.stdout.strip() == "[]", found.stdout + found.stderr  # no pybullet, numpy, cv2

    assert in_venv(bin_dir, "trc", "--version", cwd=cwd).stdout.strip().startswith("trc ")
    checked = in_venv(bin_dir, "trc", "check", seeker, cwd=cwd)
    assert checked.returncode == 0 and checked.stderr == "", checked.stderr
    ran = in_venv(bin_dir, "trc", "run", seeker, "--percepts", script, cwd=cwd)
    assert ran.returncode == 0, ran.stderr
    here = subprocess.run(
        [sys.executable, "-m", "trlang.cli", "run", seeker, "--percepts", script],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert ran.stdout == here.stdout and ran.stdout.count("\n") >= 4
    repl = in_venv(bin_dir, "trc", "repl", seeker, stdin="actions\nquit\n", cwd=cwd)
    assert repl.returncode == 0, repl.stderr
    assert "actions: turn(left)" in repl.stdout

    towers = str(PROGRAMS / "towers.tr")
    robot = in_venv(bin_dir, "trc", "run", towers, "--world", "pybullet", cwd=cwd)
    assert robot.returncode == 2 and robot.stdout == ""
    extra = "pip install 'trlang[robot]'"
    assert robot.stderr == f"trc run: the pybullet world needs the robot extra: {extra}\n"
    in_repl = in_venv(bin_dir, "trc", "repl", towers, "--world", "pybullet", cwd=cwd)
    assert in_repl.returncode == 2  # (the REPL says its errors on standard output)
    assert in_repl.stdout == f"trc repl: the pybullet world needs the robot extra: {extra}\n"
    symbolic = ["trc", "run", towers, "--world", "symbolic", "--scenario", "two_small", "--quiet"]
    apart = in_venv(bin_dir, *symbolic, "--distributed", cwd=cwd)
    zenoh = "pip install 'trlang[distributed]'"
    assert apart.returncode == 2 and apart.stdout == ""
    assert apart.stderr == f"trc run: Zenoh is not installed: {zenoh}\n"
    sym = in_venv(bin_dir, *symbolic, cwd=cwd)
    if version >= (3, 11):  # (the symbolic world is pure Python: it needs no extra)
        assert sym.returncode == 0 and "goal REACHED" in sym.stdout, sym.stdout + sym.stderr
    else:  # (its scenario files need tomli, in the robot extra, before 3.11)
        assert sym.stderr == f"trc run: the symbolic world needs the robot extra: {extra}\n"


def test_the_bare_install_checks_and_runs_without_the_robot(wheels: Path, tmp_path: Path) -> None:
    """The language alone, in a fresh venv: ~20 s (building the wheel is most of it)."""
    bin_dir = bare_venv(sys.executable, wheels, tmp_path)
    check_bare_install(bin_dir, tmp_path, sys.version_info[:2])


def _other_python(minor: int) -> str | None:
    """A Python 3.``minor`` on this machine (on the path, or one pyenv has), if any."""
    pyenv = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv")) / "versions"
    candidates = [shutil.which(f"python3.{minor}"), *sorted(pyenv.glob(f"3.{minor}.*/bin/python3"))]
    for exe in candidates:
        if exe is None:
            continue
        done = subprocess.run(
            [str(exe), "-c", "import sys, venv; print(*sys.version_info[:2])"],
            capture_output=True,
            text=True,
            env=_clean_env(),
            timeout=60,
        )
        if done.returncode == 0 and done.stdout.split() == ["3", str(minor)]:
            return str(exe)
    return None


@pytest.mark.slow
@pytest.mark.parametrize("minor", [m for m in (10, 12, 13) if m != sys.version_info[1]])
def test_the_bare_install_on_the_other_pythons(minor: int, wheels: Path, tmp_path: Path) -> None:
    """``requires-python >= 3.10``: the same on each other Python found here."""
    python = _other_python(minor)
    if python is None:
        pytest.skip(f"no Python 3.{minor} here")
    bin_dir = bare_venv(python, wheels, tmp_path)
    check_bare_install(bin_dir, tmp_path, (3, minor))

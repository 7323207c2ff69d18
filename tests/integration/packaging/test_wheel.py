"""The project as an installed package, not a checkout: build the wheel, install it into a
fresh venv, and run `exemplar migrate` and `exemplar serve` from an empty directory on SQLite.

The venv gets the wheel alone (`--no-deps`); a .pth file lends it the shared venv's
site-packages for the dependencies, so nothing is downloaded. PYTHONPATH is cleared: the
package must be found in the venv, and its migrations and data inside the package.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig
import time
import venv
import zipfile
from pathlib import Path

import httpx
import pytest

pytestmark = [pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The bin/ directory of a fresh venv with the exemplar wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy: building writes build/ and *.egg-info next to the sources
    for tree in ("app", "migrations"):  # migrations/ ships as app.store.migrations (setup.py)
        shutil.copytree(ROOT / tree, src / tree, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / name, src / name)
    dist = tmp / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(dist), str(src)], check=True, timeout=300)
    wheel = next(dist.glob("exemplar-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for packaged in ("app/store/migrations/env.py", "app/store/migrations/script.py.mako",
                     "app/store/migrations/versions/0001_initial.py", "app/seeds/math.jsonl",
                     "app/llm/prompts/code_pot.toml"):
        assert packaged in names, f"{packaged} is not in the wheel"

    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             check=True, capture_output=True, text=True).stdout.strip()
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                    "--no-index", "-q", str(wheel)], check=True, timeout=300)
    # dependencies from the running venv, after the new venv's own site-packages
    Path(purelib, "zz_shared_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return env_dir / "bin"


def _env(cwd: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_") and k != "PYTHONPATH"}
    return {**env, "HOME": str(cwd), "EXEMPLAR_LLM_START": "lazy"}


def test_the_package_comes_from_the_venv_not_the_checkout(installed, tmp_path):
    out = subprocess.run([str(installed / "python"), "-c", "import app; print(app.__file__)"],
                         cwd=tmp_path, env=_env(tmp_path), check=True, capture_output=True, text=True)
    assert out.stdout.startswith(str(installed.parent)), out.stdout


def test_migrate_and_serve_from_another_directory(installed, tmp_path):
    env = _env(tmp_path)
    out = subprocess.run([str(installed / "exemplar"), "migrate"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "exemplar.db").exists(), "the default database is not ./exemplar.db"

    port = _free_port()
    server = subprocess.Popen([str(installed / "exemplar"), "serve", "--port", str(port)], cwd=tmp_path,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while True:
            assert server.poll() is None, server.stdout.read()[-3000:]
            try:
                if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "exemplar serve did not answer /healthz"
            time.sleep(0.3)
        r = httpx.post(f"http://127.0.0.1:{port}/v1/pools", json={"name": "p", "domain": "math"}, timeout=30)
        assert r.status_code == 201, r.text
        assert httpx.get(f"http://127.0.0.1:{port}/v1/pools/p", timeout=30).json()["name"] == "p"
    finally:
        server.send_signal(signal.SIGINT)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()

"""The stack: one package list that everything installs from."""

import os
import subprocess
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parents[1]


def packages():
    lines = (TOP / "stack" / "packages.txt").read_text().splitlines()
    return [ln.split("#")[0].strip() for ln in lines if ln.split("#")[0].strip()]


def test_everything_reads_the_one_package_list():
    assert "python3-dolfinx-real" in packages()
    assert "stack/packages.txt" in (TOP / "Dockerfile").read_text()
    assert "packages.txt" in (TOP / "stack" / "run").read_text()
    assert "stack/run test" in (TOP / ".ci" / "run").read_text()
    assert "stack/run test" in (TOP / "README.md").read_text()


def test_dolfinx_is_new_enough():
    from fibrousx import compat

    assert compat.VERSION >= (0, 9)


@pytest.mark.skipif(not os.environ.get("FIBROUSX_IN_STACK"), reason="only inside the stack's Debian root")
def test_stack_root_has_every_listed_package():
    out = subprocess.run(["dpkg-query", "-W", "-f=${Package} ${Status}\n", *packages()],
                         capture_output=True, text=True)
    installed = {ln.split()[0] for ln in out.stdout.splitlines() if ln.endswith("install ok installed")}
    assert set(packages()) <= installed, set(packages()) - installed


def test_docker_image_leaves_out_local_state():
    """The image makes its own .venv, form cache and meshes; the checkout's
    (and its outputs, version control) stay out of the build context."""
    lines = (TOP / ".dockerignore").read_text().splitlines()
    ignored = {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}
    assert {".git", ".venv", "output", "**/__pycache__", "meshes/cache"} <= ignored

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


@pytest.mark.skipif(not os.environ.get("FIBROUSX_STACK_KEY"), reason="only inside a Debian root of stack/run")
def test_results_record_the_roots_versions_key():
    import hashlib

    from fibrousx.results import provenance

    listed = Path("/etc/fibrousx-stack-versions").read_bytes()
    assert b"python3-dolfinx-real " in listed
    assert provenance()["stack"] == {"suite": os.environ["FIBROUSX_IN_STACK"],
                                     "key": hashlib.sha256(listed).hexdigest()[:12]}


@pytest.mark.skipif(os.geteuid() != 0, reason="stack/run builds Debian roots as root")
def test_two_stack_runs_needing_the_same_root_build_it_once(tmp_path):
    """The second waits for the first's build (a fake one: 3 s, one
    package), then uses its root."""
    import hashlib
    import time

    builds = tmp_path / "builds"
    builder = tmp_path / "builder"
    builder.write_text(f'#!/bin/sh\nset -e\necho "$1" >>{builds}\nsleep 3\nmkdir -p "$1/etc"\n'
                       'echo "fake 1.0 all" >"$1/etc/fibrousx-stack-versions"\n')
    builder.chmod(0o755)
    env = {**os.environ, "FIBROUSX_STACK_CACHE": str(tmp_path / "cache"), "FIBROUSX_STACK_BUILDER": str(builder),
           "FIBROUSX_DEBIAN_MIRROR": "http://127.0.0.1:9/debian"}  # unreachable: the archive is not checked
    run = [str(TOP / "stack" / "run"), "--suite", "sid", "build"]
    first = subprocess.Popen(run, env=env, stderr=subprocess.PIPE, text=True)
    for _ in range(100):
        if builds.exists():
            break
        time.sleep(0.1)
    second = subprocess.Popen(run, env=env, stderr=subprocess.PIPE, text=True)
    errs = [p.communicate(timeout=60)[1] for p in (first, second)]
    assert [first.returncode, second.returncode] == [0, 0], errs
    assert len(builds.read_text().splitlines()) == 1, errs
    assert "waiting for it" in errs[1] and "building the Debian" not in errs[1], errs[1]
    key = hashlib.sha256(b"fake 1.0 all\n").hexdigest()[:12]
    assert all(f"versions key {key}" in e for e in errs), errs


def test_docker_image_leaves_out_local_state():
    """The image makes its own .venv, form cache and meshes; the checkout's
    (and its outputs, version control) stay out of the build context."""
    lines = (TOP / ".dockerignore").read_text().splitlines()
    ignored = {ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")}
    assert {".git", ".venv", "output", "**/__pycache__", "meshes/cache"} <= ignored

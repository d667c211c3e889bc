# Shared fixtures of the Python tests (ctest entries python_* in tests/python/CMakeLists.txt).
# SPDX-License-Identifier: MIT
"""Paths come from the environment ctest sets: ENVMOTION_CLI (bin/envmotion), ENVMOTION_DATA_DIR
(../shared/data), ENVMOTION_SOURCE_DIR. torch missing: the tests that need it fail under CI=true
and are skipped with a message elsewhere (the same rule as the real data)."""
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.environ.get("ENVMOTION_SOURCE_DIR", os.path.normpath(os.path.join(HERE, "..", "..")))
sys.path.insert(0, HERE)


def in_ci():
    return os.environ.get("CI", "").lower() == "true"


def require(module, why):
    """Imports `module`; when it is missing fails under CI=true, else skips the test with `why`."""
    try:
        return __import__(module)
    except ImportError as e:
        msg = "%s is not installed (%s): %s (Debian: apt-get install python3-%s)" % (module, e, why, module)
        if in_ci():
            pytest.fail("CI=true: " + msg)
        pytest.skip(msg)


@pytest.fixture
def torch():
    return require("torch", "the PyTorch trainer and its parity tests need it")


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("ENVMOTION_CLI", os.path.join(SOURCE, "build", "bin", "envmotion"))
    if not os.path.exists(path):
        if in_ci():
            pytest.fail("CI=true: the envmotion CLI is missing at %s (set ENVMOTION_CLI)" % path)
        pytest.skip("the envmotion CLI is not built at %s (set ENVMOTION_CLI)" % path)
    return path


@pytest.fixture(scope="session")
def data_dir():
    d = os.environ.get("ENVMOTION_DATA_DIR", os.path.join(SOURCE, "..", "shared", "data"))
    if not os.path.isdir(os.path.join(d, "mocap", "cmu")):
        if in_ci():
            pytest.fail("CI=true: the shared data is missing at %s (ENVMOTION_DATA_DIR)" % d)
        pytest.skip("the shared data is not at %s (set ENVMOTION_DATA_DIR)" % d)
    return d


def run(cmd, **kw):
    """Runs a command; on failure the assertion shows its stdout and stderr."""
    r = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert r.returncode == 0, "%s\nexit %d\nstdout:\n%s\nstderr:\n%s" % (" ".join(cmd), r.returncode, r.stdout, r.stderr)
    return r


def python_env(extra_path=None):
    env = dict(os.environ)
    parts = [os.path.join(SOURCE, "python")] + ([extra_path] if extra_path else [])
    env["PYTHONPATH"] = os.pathsep.join(parts + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env

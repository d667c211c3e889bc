#!/usr/bin/python3
# ctest's entry into pytest: runs the named test files of tests/python with Debian's interpreter.
# SPDX-License-Identifier: MIT
"""usage: run_pytest.py FILE.py ... [-- PYTEST ARGS]

pytest missing: fails under CI=true, else exits 77 (ctest's SKIP_RETURN_CODE) with a message.
pytest's exit 5 (no test collected) is a failure: a ctest entry must run something."""
import os
import sys

try:
    import pytest
except ImportError as e:
    msg = "pytest is not installed for %s (%s): apt-get install python3-pytest" % (sys.executable, e)
    if os.environ.get("CI", "").lower() == "true":
        sys.exit("CI=true: " + msg)
    print("SKIPPED: " + msg)
    sys.exit(77)

here = os.path.dirname(os.path.abspath(__file__))
args = sys.argv[1:]
extra = []
if "--" in args:
    i = args.index("--")
    args, extra = args[:i], args[i + 1:]
files = [a if os.path.isabs(a) else os.path.join(here, a) for a in args]
code = pytest.main(["-q", "-rs", "-p", "no:cacheprovider", "--rootdir", here] + files + extra)
sys.exit(1 if code == 5 else int(code))

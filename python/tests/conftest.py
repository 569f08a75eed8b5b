"""Shared helpers: the `doie` binary the package is compared with.

The binary is $DOIE_BIN, else the workspace's target/release/doie or target/debug/doie.
Without one, the comparisons with the CLI skip, unless DOIE_REQUIRE_PYTHON=1 (CI),
where they fail.
"""

import csv
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _find_bin():
    env = os.environ.get("DOIE_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "doie"
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="session")
def doie_bin():
    p = _find_bin()
    if p is None or not p.is_file():
        msg = "no doie binary (set DOIE_BIN or run cargo build): the comparisons with the CLI were skipped"
        if os.environ.get("DOIE_REQUIRE_PYTHON") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return p


def run_cli(bin_path, *args, cwd=None):
    """Runs the CLI; returns its stdout, failing the test with stderr on an error."""
    r = subprocess.run([str(bin_path), *map(str, args)], capture_output=True, text=True, cwd=cwd)
    if r.returncode != 0:
        pytest.fail(f"doie {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r.stdout


def read_csv(text_or_path):
    """Rows of a CSV file or text as lists of strings, the header first."""
    text = Path(text_or_path).read_text() if isinstance(text_or_path, Path) else text_or_path
    return list(csv.reader(text.splitlines()))


def write_csv(path, rows, header=None):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        if header:
            w.writerow(header)
        for r in rows:
            w.writerow([repr(float(x)) for x in r])

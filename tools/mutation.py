#!/usr/bin/env python3
"""Mutation testing of the core modules that the suite tests without QGIS: cosmic-ray changes
one operator at a time in a module (in place, restored after each run) and runs that module's
tests; a mutant the tests do not notice "survives". Prints the share killed per module.

Usage (make mutation): .build/mutation-venv/bin/python tools/mutation.py [--python /usr/bin/python3]
       [--modules metrics,geodesy] [--timeout 60]
Sessions are kept in .build/mutation/<module>.sqlite, so a rerun goes on where it stopped. The
files of the checkout are mutated while it runs: do not edit or test in it meanwhile.
"""
import argparse
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / ".build" / "mutation"
#: core module → the tests that exercise it without QGIS
MODULES = {
    "metrics": ["test/test_core_metrics.py"],
    "geodesy": ["test/test_core_geodesy.py"],
    "clustering": ["test/test_core_clustering.py"],
    "map_prior": ["test/test_core_map_prior.py"],
    "panorama": ["test/test_core_panorama.py"],
    "mrf": ["test/test_core_mrf.py"],
    "triangulation": ["test/test_core_triangulation.py"],
    "uncertainty": ["test/test_core_triangulation.py", "test/test_classes_and_uncertainty.py"],
    "sfm_geometry": ["test/test_core_sfm_geometry.py", "test/test_core_sfm_helpers.py"],
}
CONFIG = """[cosmic-ray]
module-path = "core/{module}.py"
timeout = {timeout}
excluded-modules = []
test-command = "{python} -m pytest -x -q -p no:cacheprovider {tests}"

[cosmic-ray.distributor]
name = "local"
"""


def run_module(module, python, timeout):
    OUT.mkdir(parents=True, exist_ok=True)
    config, session = OUT / f"{module}.toml", OUT / f"{module}.sqlite"
    config.write_text(CONFIG.format(module=module, timeout=timeout, python=python, tests=" ".join(MODULES[module])))
    bin_dir = Path(sys.executable).parent
    if not session.exists():
        subprocess.run([bin_dir / "cosmic-ray", "init", config, session], cwd=REPO, check=True)
    subprocess.run([bin_dir / "cosmic-ray", "exec", config, session], cwd=REPO, check=True)
    rate = subprocess.run([bin_dir / "cr-rate", "--estimate", session], cwd=REPO, capture_output=True, text=True)
    survival = float(rate.stdout.split()[0]) if rate.returncode == 0 and rate.stdout.strip() else float("nan")
    count = subprocess.run([bin_dir / "cr-report", session], cwd=REPO, capture_output=True, text=True).stdout
    total = next((line.split(":")[1].strip() for line in count.splitlines() if line.startswith("total jobs")), "?")
    return 100.0 - survival, total


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default="/usr/bin/python3", help="the interpreter that runs the tests")
    parser.add_argument("--modules", default=",".join(MODULES))
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per mutant before it counts as killed")
    args = parser.parse_args()
    rows = []
    for module in args.modules.split(","):
        killed, total = run_module(module, args.python, args.timeout)
        rows.append((module, total, killed))
        print(f"core/{module}.py: {killed:.1f} % of {total} mutants killed", flush=True)
    print("\n| module | mutants | killed |\n|---|---:|---:|")
    for module, total, killed in rows:
        print(f"| core/{module}.py | {total} | {killed:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Mutation testing of the core modules that the suite tests without QGIS: cosmic-ray changes
one operator at a time in a module (in place, restored after each run) and runs that module's
tests; a mutant the tests do not notice "survives". Prints the share killed per module.

Usage (make mutation): .build/mutation-venv/bin/python tools/mutation.py [--python /usr/bin/python3]
       [--modules metrics,geodesy] [--timeout 30] [--retest-survivors] [--survivors] [--minutes 10]
Sessions are kept in .build/mutation/<module>.sqlite, so a rerun goes on where it stopped; a
session is made anew when its module's text changed. The files of the checkout are mutated
while it runs: do not edit or test in it meanwhile.

Equivalent mutants (changes that cannot alter behaviour) are excluded by a `# pragma: no mutate`
comment on their line, with the reason above it, only where every mutant of that line is
equivalent; they are counted apart, not as killed. Other equivalent mutants count as survivors.
"""
import argparse
import hashlib
import json
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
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
    "triangulation": ["test/test_core_triangulation.py", "test/test_core_multiview.py"],
    "uncertainty": ["test/test_core_uncertainty.py"],
    "sfm_geometry": ["test/test_core_sfm_geometry.py", "test/test_core_sfm_helpers.py"],
}
#: through the fork server (tools/mutation_runner.py: numpy, scipy and pytest imported once);
#: -x: a mutant is killed at its first failing test; no cache plugin: nothing written per run
TEST_COMMAND = "{python} tools/mutation_runner.py run {socket} -x -q -p no:cacheprovider {tests}"
SOCKET = OUT / "runner.sock"
#: Not run: bitwise replacements of arithmetic (a + b → a | b, a << b, …). On the core's float
#: arithmetic they raise TypeError, killed by any test that runs the line, so they measure no
#: more than the line's other mutants; leaving them out halves a run. Counted apart, not as kills.
EXCLUDED_OPERATORS = [r"core/ReplaceBinaryOperator_\w+_(BitOr|BitAnd|BitXor|LShift|RShift)$"]
CONFIG = """[cosmic-ray]
module-path = "core/{module}.py"
timeout = {timeout}
excluded-modules = []
test-command = "{test_command}"

[cosmic-ray.distributor]
name = "local"

[cosmic-ray.filters.operators-filter]
exclude-operators = {excluded}
"""


def _tool(name):
    return Path(sys.executable).parent / name


def open_session(module, test_command, timeout):
    """The module's session, made anew (and its pragma-marked mutants skipped) when the module changed."""
    OUT.mkdir(parents=True, exist_ok=True)
    config, session = OUT / f"{module}.toml", OUT / f"{module}.sqlite"
    stamp = OUT / f"{module}.sha256"
    # a pragma added at a line's end moves no mutant: the session stays, the filter below skips it
    text = re.sub(r"[ \t]*# pragma: no mutate[^\n]*", "", (REPO / "core" / f"{module}.py").read_text())
    digest = hashlib.sha256(text.encode()).hexdigest()
    # the runner stops a looping mutant at `timeout`; cosmic-ray's own limit is only a backstop
    config.write_text(CONFIG.format(module=module, timeout=2 * timeout, test_command=test_command,
                                    excluded=json.dumps(EXCLUDED_OPERATORS)))
    if not session.exists() or not stamp.exists() or stamp.read_text() != digest:
        session.unlink(missing_ok=True)
        subprocess.run([_tool("cosmic-ray"), "init", config, session], cwd=REPO, check=True)
        stamp.write_text(digest)
    subprocess.run([_tool("cr-filter-pragma"), session], cwd=REPO, check=True)
    subprocess.run([_tool("cr-filter-operators"), session, config], cwd=REPO, check=True)  # pending ones only
    return config, session


def outcomes(session):
    """Counts of a session's mutants: all, killed, survived, equivalent (pragma), bitwise (not
    run, or not counted where an earlier run did run them) and not run yet."""
    excluded = re.compile("|".join(EXCLUDED_OPERATORS))
    counts = dict.fromkeys(("all", "killed", "survived", "equivalent", "bitwise", "pending"), 0)
    with sqlite3.connect(session) as db:
        rows = db.execute("SELECT s.operator_name, r.worker_outcome, r.test_outcome FROM mutation_specs s"
                          " LEFT JOIN work_results r USING (job_id)").fetchall()
    for operator, worker, test in rows:
        counts["all"] += 1
        if excluded.match(operator):
            counts["bitwise"] += 1
        elif worker == "SKIPPED":
            counts["equivalent"] += 1
        elif worker is None:
            counts["pending"] += 1
        else:
            counts["survived" if test == "SURVIVED" else "killed"] += 1
    return counts


def survivors(session):
    """The surviving mutants (bitwise ones included where an earlier run ran them): line,
    operator and the changed line."""
    with sqlite3.connect(session) as db:
        rows = db.execute(
            "SELECT s.start_pos_row, s.operator_name, r.diff FROM work_results r JOIN mutation_specs s"
            " USING (job_id) WHERE r.test_outcome = 'SURVIVED' ORDER BY s.start_pos_row, s.start_pos_col")
        for row, operator, diff in rows:
            added = [line[1:].strip() for line in diff.splitlines()
                     if line.startswith("+") and not line.startswith("+++")]
            yield row, operator.rsplit("/", 1)[-1], added[-1] if added else ""


def retest_survivors(session, module, test_command):
    """Runs each surviving mutant again against the current tests (cosmic-ray mutate-and-test,
    which puts the module back), marking those now killed; mutants never run stay unrun."""
    with sqlite3.connect(session) as db:
        jobs = db.execute("SELECT s.job_id, s.operator_name, s.occurrence FROM work_results r JOIN mutation_specs s"
                          " USING (job_id) WHERE r.test_outcome = 'SURVIVED'").fetchall()
    for job_id, operator, occurrence in jobs:
        out = subprocess.run([_tool("cosmic-ray"), "mutate-and-test", f"core/{module}.py", operator, str(occurrence),
                              test_command], cwd=REPO, capture_output=True, text=True)
        result = json.loads(out.stdout or "{}")
        if result.get("test_outcome") == "killed":
            with sqlite3.connect(session) as db:
                db.execute("UPDATE work_results SET test_outcome = 'KILLED', output = ? WHERE job_id = ?",
                           (result.get("output"), job_id))


def start_runner(python, timeout):
    """The fork server, in the tests' interpreter, one BLAS thread (2-core machines)."""
    OUT.mkdir(parents=True, exist_ok=True)
    SOCKET.unlink(missing_ok=True)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", QT_QPA_PLATFORM="offscreen")
    server = subprocess.Popen([python, REPO / "tools" / "mutation_runner.py", "serve", SOCKET, str(timeout)],
                              cwd=REPO, env=env)
    for _ in range(600):
        if SOCKET.exists():
            return server
        time.sleep(0.1)
    server.kill()
    raise RuntimeError("the mutation runner did not start")


def run_exec(config, session, module, minutes):
    """cosmic-ray exec, stopped after `minutes` (None: never): it takes pending mutants in random
    order, so a stopped run is a random sample. The module's text is put back whatever happens
    (a stopped exec may leave its current mutant in the file)."""
    path = REPO / "core" / f"{module}.py"
    original = path.read_bytes()
    proc = subprocess.Popen([_tool("cosmic-ray"), "exec", config, session], cwd=REPO)
    try:
        proc.wait(timeout=None if minutes is None else 60.0 * minutes)
    except subprocess.TimeoutExpired:
        proc.terminate()
        proc.wait()
    finally:
        if path.read_bytes() != original:
            path.write_bytes(original)
    if proc.returncode not in (0, -signal.SIGTERM):
        raise RuntimeError(f"cosmic-ray exec failed on core/{module}.py")


def run_module(module, python, timeout, retest, server, minutes=None):
    test_command = TEST_COMMAND.format(python=python, socket=SOCKET, tests=" ".join(MODULES[module]))
    start = time.monotonic()
    subprocess.run(test_command.split(), cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    seconds = time.monotonic() - start
    print(f"core/{module}.py: its tests take {seconds:.1f} s unmutated", flush=True)
    config, session = open_session(module, test_command, timeout)
    if retest:
        retest_survivors(session, module, test_command)
    run_exec(config, session, module, minutes)
    if server.poll() is not None:  # its clients fail, which cosmic-ray would count as kills
        raise RuntimeError(f"the mutation runner stopped: the results of core/{module}.py are void")
    return dict(outcomes(session), test_seconds=seconds)


def run_and_report(module, args, server):
    """Runs one module's mutants and prints its score: (module, counts, % killed)."""
    start = time.monotonic()
    c = run_module(module, args.python, args.timeout, args.retest_survivors, server, args.minutes)
    run = c["killed"] + c["survived"]
    score = 100.0 * c["killed"] / max(run, 1)
    # a sample of `run` of the run + pending mutants: 95 % interval with the finite-population correction
    c["margin"] = (1.96 * math.sqrt(score * (100.0 - score) / run) * math.sqrt(1 - run / (run + c["pending"]))
                   if run and c["pending"] else 0.0)
    print(f"core/{module}.py: {score:.1f} % (± {c['margin']:.1f}) of {run} mutants killed; {c['equivalent']}"
          f" equivalent and {c['bitwise']} bitwise excluded, {c['pending']} not run; {time.monotonic() - start:.0f} s",
          flush=True)
    if args.survivors:
        for row, operator, line in survivors(OUT / f"{module}.sqlite"):
            print(f"  {row}: {operator}: {line}")
    return module, c, score


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default="/usr/bin/python3", help="the interpreter that runs the tests")
    parser.add_argument("--modules", default=",".join(MODULES))
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="seconds per mutant before it counts as killed (the slowest selection takes ~3 s)")
    parser.add_argument("--retest-survivors", action="store_true",
                        help="run the surviving mutants again first (after new tests)")
    parser.add_argument("--survivors", action="store_true", help="list the surviving mutants")
    parser.add_argument("--minutes", type=float, default=None,
                        help="stop each module after this long: the mutants run are a random sample")
    args = parser.parse_args()
    server = start_runner(args.python, args.timeout)
    try:
        rows = [run_and_report(module, args, server) for module in args.modules.split(",")]
    finally:
        server.terminate()
        SOCKET.unlink(missing_ok=True)
    print("\n| module | its tests, unmutated | mutants run | killed | equivalent, excluded | bitwise, not run |"
          " not run yet |\n|---|---:|---:|---:|---:|---:|---:|")
    for module, c, score in rows:
        margin = f" ± {c['margin']:.1f}" if c["pending"] else ""
        print(f"| core/{module}.py | {c['test_seconds']:.1f} s | {c['killed'] + c['survived']} | "
              f"{score:.1f}{margin} % |"
              f" {c['equivalent']} | {c['bitwise']} | {c['pending']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

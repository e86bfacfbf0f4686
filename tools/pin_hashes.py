#!/usr/bin/env python3
"""Write the sha256 of every file PyPI has for each pinned `name==version` of a requirements
file beside the pin (`--hash=sha256:…`), so that `pip install --require-hashes` (make deps, the
in-QGIS installer) refuses a tampered or substituted wheel, on every platform a user has.

Usage: python3 tools/pin_hashes.py requirements.txt [more.txt …]   (rewrites them in place)
"""
import json
import re
import sys
import urllib.request
from pathlib import Path

SIMPLE = "https://pypi.org/simple/{}/"
PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([A-Za-z0-9_.+\-]+)")


def normalise(text):
    return re.sub(r"[-_.]+", "_", text).lower()


def file_hashes(name, version):
    """sha256 of each file of name==version on PyPI (its JSON simple API, PEP 691)."""
    request = urllib.request.Request(SIMPLE.format(name.lower()),
                                     headers={"Accept": "application/vnd.pypi.simple.v1+json"})
    with urllib.request.urlopen(request, timeout=60) as response:
        files = json.load(response)["files"]
    prefix = normalise(f"{name}-{version}-")
    hashes = sorted(f["hashes"]["sha256"] for f in files if normalise(f["filename"]).startswith(prefix))
    if not hashes:
        raise SystemExit(f"PyPI has no files for {name}=={version}")
    return hashes


def rewrite(path):
    lines, out = Path(path).read_text(encoding="utf-8").splitlines(), []
    for line in lines:
        if line.lstrip().startswith("--hash") or line.strip() == "\\":
            continue  # the previous hashes, written again below
        match = PIN.match(line.strip())
        if not match:
            out.append(line)
            continue
        hashes = file_hashes(*match.groups())
        out.append(f"{match.group(0)} \\")
        out += [f"    --hash=sha256:{h}" + (" \\" if i < len(hashes) - 1 else "") for i, h in enumerate(hashes)]
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")


if __name__ == "__main__":
    for name in sys.argv[1:] or ["requirements.txt"]:
        rewrite(name)
        print(f"{name}: hashes written")

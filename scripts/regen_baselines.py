#!/usr/bin/env python3
"""Regenerates tests/data/baselines/*.json with the current models/default.smm: runs each
baseline's own 'regenerate' command (stored in it) and keeps its 'regression' block.
Usage (from the repository root, after scripts/build): python3 scripts/regen_baselines.py"""
import json, pathlib, subprocess, sys

root = pathlib.Path(__file__).resolve().parent.parent
semmap = root / "build" / "server" / "semmap"
if not semmap.exists():
    sys.exit(f"{semmap} not found: run scripts/build first")
for path in sorted((root / "tests" / "data" / "baselines").glob("*.json")):
    base = json.loads(path.read_text())
    command = base["regression"]["regenerate"].split("  (then")[0].replace("semmap ", f"{semmap} ")
    print(f"{path.name}: {command}", file=sys.stderr)
    out = subprocess.run(command, shell=True, cwd=root, check=True, capture_output=True, text=True).stdout
    fresh = json.loads(out[out.index("{"):])  # `semmap record` prints a summary line first
    fresh = {"regression": base["regression"], **{k: fresh[k] for k in sorted(fresh)}}
    path.write_text(json.dumps(fresh, indent=1) + "\n")

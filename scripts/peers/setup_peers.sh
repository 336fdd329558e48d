#!/usr/bin/env bash
# Build the benchmark-only venv .venv-peers with KumarRobotics CoverageControl, the chapter 4
# coverage peer of `coopsearch bench coverage --peer coveragecontrol`.
#
# CoverageControl is GPL-3.0 and pulls torch: it lives ONLY here, in its own venv, and is
# never a dependency of the project (nothing under src/ imports it; the benchmark talks to it
# through scripts/peers/coveragecontrol_cvt.py in a subprocess).  Known to work (PEERS.md):
# the CPU torch 2.13.0 that lies on these machines, torch_geometric 2.8.1, coverage-control
# 1.3.1, Python 3.11.  Its `import torchvision` cannot load beside that torch build; the CVT
# baselines use none of it, so a stub package inside this venv (never the project's) satisfies
# the import.
#
# Idempotent: a stamp file records what was installed; a second run with the same pins and
# the same interpreter does nothing.  Usage: scripts/peers/setup_peers.sh [--force]
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
VENV="${PEERS_VENV:-$ROOT/.venv-peers}"
PY="${PY:-python3}"
TORCH_PIN='torch==2.13.0'
PEER_PKGS=(torch_geometric coverage-control)
STAMP="$VENV/.peers.stamp"
WANT="torch=${TORCH_PIN} pkgs=${PEER_PKGS[*]} python=$("$PY" -c 'import sys; print(sys.version.split()[0])')"

if [[ "${1:-}" == "--force" ]]; then
    rm -f "$STAMP"
elif [[ $# -gt 0 ]]; then
    echo "usage: $0 [--force]" >&2
    exit 2
fi

if [[ -f "$STAMP" && "$(cat "$STAMP")" == "$WANT" && -x "$VENV/bin/python" ]]; then
    echo "setup_peers: $VENV is up to date ($WANT)"
    exit 0
fi

if [[ ! -x "$VENV/bin/python" ]]; then
    "$PY" -m venv "$VENV"
fi
# torch first and pinned, so that torch_geometric and coverage-control do not pick another.
"$VENV/bin/python" -m pip install -q "$TORCH_PIN"
"$VENV/bin/python" -m pip install -q "$TORCH_PIN" "${PEER_PKGS[@]}"

# The torchvision stub: an empty package in this venv's site-packages (nowhere else).
SITE="$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
if "$VENV/bin/python" -c 'import torchvision' 2>/dev/null; then
    :  # a working torchvision (or the stub from an earlier run) is already importable
else
    # A PyPI torchvision that cannot load beside this torch would shadow the stub: remove it.
    "$VENV/bin/python" -m pip uninstall -q -y torchvision 2>/dev/null || true
    mkdir -p "$SITE/torchvision"
    cat > "$SITE/torchvision/__init__.py" <<'STUB'
"""Stub for coverage_control's unconditional `import torchvision` (benchmark venv only).

The PyPI torchvision wheel does not load beside the CPU torch build of these machines, and the
CVT baselines (coverage_control.algorithms) use nothing from it.  Written by
scripts/peers/setup_peers.sh.
"""
STUB
fi

# Smoke test: the benchmark's own peer script, three Lloyd steps on a small world.
SMOKE_SPEC='{"world_cells": 32, "starts": [[5, 5], [20, 8], [12, 25]], "iterations": 3,
  "features": {"means": [[10, 10], [22, 20]], "sigmas": [5, 7], "weights": [1, 2]}}'
if ! answer="$(echo "$SMOKE_SPEC" |
    "$VENV/bin/python" "$ROOT/scripts/peers/coveragecontrol_cvt.py" 2>"$VENV/.smoke.log")"; then
    echo "setup_peers: the smoke test failed; its stderr:" >&2
    tail -n 20 "$VENV/.smoke.log" >&2
    exit 1
fi
echo "$answer" | "$VENV/bin/python" -c 'import json, sys; d = json.load(sys.stdin)
print("setup_peers: coverage_control", d["version"], d["algorithm"], "ran", d["iterations"],
      "iterations")'

echo "$WANT" > "$STAMP"
echo "setup_peers: $VENV ready ($WANT)"

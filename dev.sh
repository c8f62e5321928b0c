#!/usr/bin/env bash
# One entry point for a fresh machine: creates .venv, installs the project, then runs a job.
#   ./dev.sh run [ARGS...]   the main job (`hil ARGS...`, default: `hil run`, the walker walking
#                            over CAN on the virtual bus)
#   ./dev.sh test [PYTEST ARGS...]   lint (ruff), type-check (mypy), the import contract
#                            (import-linter) and the test suite (pytest)
#   ./dev.sh bench           the benchmarks, printed as tables
set -euo pipefail
cd "$(dirname "$0")"
VENV=.venv
stamp="$VENV/.installed-$(sha1sum pyproject.toml | cut -c1-12)"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
if [ ! -f "$stamp" ]; then
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
    "$VENV/bin/python" -m pip install --quiet -e '.[dev]'
    rm -f "$VENV"/.installed-*
    touch "$stamp"
fi
export MPLBACKEND=Agg
job="${1:-run}"
shift || true
case "$job" in
    run)
        if [ "$#" -eq 0 ]; then
            set -- run
        fi
        exec "$VENV/bin/hil" "$@"
        ;;
    test)
        "$VENV/bin/ruff" check .
        "$VENV/bin/ruff" format --check .
        "$VENV/bin/mypy"
        "$VENV/bin/lint-imports"
        # every core: the SocketCAN suite's VM on one, the rest beside it (-n 0: one process)
        exec "$VENV/bin/pytest" -n auto --dist worksteal "$@"
        ;;
    bench)
        for script in bench/bench_*.py; do
            "$VENV/bin/python" -m "bench.$(basename "$script" .py)"
        done
        ;;
    *)
        echo "usage: ./dev.sh run|test|bench [ARGS...]" >&2
        exit 2
        ;;
esac

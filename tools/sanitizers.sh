#!/usr/bin/env bash
# Both FMU sets built with AddressSanitizer and UndefinedBehaviorSanitizer run the FMI catalogue and the
# forged-state fuzz: every finding is fatal, and the run must end with none (tests/sanitized.py).
set -euo pipefail
cd "$(dirname "$0")/.."
exec .venv/bin/python tests/sanitized.py "$@"

"""Rewrite the shipped comparison (metrics.csv, and the digest of every run's recording) from the code as it is.

    python tests/reference/update.py

Run it when a change of the trajectories is meant (and say so where the change is described);
tests/test_registry.py checks every comparison against these files, to the bit.
"""
import hashlib
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from fmus.controller import CONTROLLERS  # noqa: E402
from hydrostudies.compare import compare  # noqa: E402


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        compare(Path(tmp), engine="core", controllers=list(CONTROLLERS))
        (HERE / "compare" / "metrics.csv").write_text((Path(tmp) / "metrics.csv").read_text())
        lines = [f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}"
                 for p in sorted((Path(tmp) / "runs").glob("*.csv"))]
        (HERE / "compare" / "runs.sha256").write_text("\n".join(lines) + "\n")
    print(f"wrote {HERE / 'compare'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

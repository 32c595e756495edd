"""Fixtures shared by the test packages and the performance harnesses under benchmarks/."""

import sys
from pathlib import Path

# Synthetic box houses and the whole-volume TSDF reference (test and benchmark fixtures, not
# library code) live in tests/fixtures/.
sys.path.insert(0, str(Path(__file__).parent / "fixtures"))

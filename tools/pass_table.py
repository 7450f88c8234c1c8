#!/usr/bin/env python3
"""Print the pass table made from src/qrreader/plan.py's RULES, or with --write put it into docs/pipeline.md
(test/unit/test_passes.py fails while they differ)."""
import sys
from pathlib import Path

from qrreader import plan

if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        print(plan.render_table())
        sys.exit(0)
    doc = Path(__file__).resolve().parents[1] / "docs" / "pipeline.md"
    doc.write_text(plan.replace_table(doc.read_text()))

"""Rewrite the generated section of docs/benchmarks.md from the committed stream report.

    .venv/bin/python benchmarks/render_docs.py [--report benchmarks/results/stream.json]

Only the text between the section's markers changes (lola_data/stream/bench_render.py);
tests/test_benchmark_docs.py fails when the docs and the report disagree.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lola_data.stream.bench_render import update_doc

ROOT = Path(__file__).parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", type=Path, default=ROOT / "benchmarks" / "results" / "stream.json")
    ap.add_argument("--doc", type=Path, default=ROOT / "docs" / "benchmarks.md")
    a = ap.parse_args()
    a.doc.write_text(update_doc(a.doc.read_text(), json.loads(a.report.read_text())))
    print(f"{a.doc}: generated section rewritten from {a.report}")


if __name__ == "__main__":
    main()

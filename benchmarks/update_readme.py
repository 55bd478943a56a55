"""Copy the latest benchmark tables (benchmarks/results/*.md) into README.md.

The README marks each quoted table with ``<!-- NAME-table -->`` and
``<!-- /NAME-table -->``; everything between is replaced by results/NAME.md.

    python benchmarks/update_readme.py [NAME ...]   (only those tables, e.g. grasp perception)
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    readme = ROOT / "README.md"
    text = readme.read_text()
    only = set(sys.argv[1:])
    for name in re.findall(r"<!-- ([a-z_]+)-table -->", text):
        if only and name not in only:
            continue
        source = ROOT / "benchmarks" / "results" / f"{name}.md"
        if not source.exists():
            print(f"{name}: no {source.relative_to(ROOT)} yet; left as is")
            continue
        body = source.read_text().strip()
        if "+dirty." in body:  # see _provenance.py: the figures are of no commit
            print(f"{name}: WARNING, {source.relative_to(ROOT)} ran on uncommitted code; "
                  "re-run it from a clean checkout before publishing")
        # The body between the markers may be empty (a table not yet quoted).
        text = re.sub(rf"(<!-- {name}-table -->\n)(?:.*?\n)?(<!-- /{name}-table -->)",
                      lambda m, body=body: m.group(1) + body + "\n" + m.group(2), text,
                      flags=re.S)
        print(f"{name}: quoted {source.relative_to(ROOT)}")
    readme.write_text(text)


if __name__ == "__main__":
    main()

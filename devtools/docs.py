"""The docs' generated blocks: each holds the results file a benchmark wrote, verbatim.

    .venv/bin/python -m devtools.docs            refresh every block from its file
    .venv/bin/python -m devtools.docs --check    list the blocks that differ from their file (exit 1)

A block is ``<!-- generated: benchmarks/results/NAME.md -->`` … ``<!-- end generated -->``; the file
names the command that wrote it in its first line. ``tests/test_docs.py`` runs the check.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"(<!-- generated: (?P<path>[^ ]+) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)


def documents():
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


def blocks(text):
    """(path, body) of every generated block in a document's text."""
    return [(m.group("path"), m.group("body")) for m in BLOCK.finditer(text)]


def wanted(path: str) -> str:
    """What a block naming ``path`` must hold: the file, or a note that it has not been measured yet."""
    f = ROOT / path
    return f.read_text(encoding="utf-8").rstrip() + "\n" if f.exists() else f"*(not measured yet: `{path}` is missing)*\n"


def refresh(text: str) -> str:
    return BLOCK.sub(lambda m: m.group(1) + wanted(m.group("path")) + m.group(4), text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="only report the blocks that differ from their file")
    args = ap.parse_args(argv)
    stale = []
    for doc in documents():
        text = doc.read_text(encoding="utf-8")
        new = refresh(text)
        if new != text:
            stale.append(doc.relative_to(ROOT))
            if not args.check:
                doc.write_text(new, encoding="utf-8")
    for doc in stale:
        print(f"{'differs' if args.check else 'refreshed'}: {doc}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())

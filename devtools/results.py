"""A benchmark's report: what it prints, also written to ``benchmarks/results/<name>.md`` (or another
folder), headed by the command that measured it, the Blender line, the date and the commit, so that the
docs can include the very file the command wrote (``tests/test_docs.py`` checks that they do)."""

from __future__ import annotations

import datetime
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True,
                               text=True).stdout.strip()
    except OSError:
        return "unknown"
    return (head or "unknown") + ("+" if dirty else "")


def command_line(module: str, argv) -> str:
    """The command as a user types it from the repository root."""
    args = " ".join(str(a) for a in argv)
    return f".venv/bin/python -m {module}" + (f" {args}" if args else "")


class Report:
    """Lines and tables a benchmark prints as it goes, and writes as one Markdown file at the end."""

    def __init__(self, name: str, command: str, out: Path | None = None):
        self.name = name
        self.command = command
        self.out = Path(out) if out is not None else RESULTS
        self.lines: list[str] = []

    def line(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(text)

    def table(self, header, rows) -> None:
        """A Markdown table: ``header`` a list of column names, ``rows`` lists of cells (already formatted)."""
        self.line("| " + " | ".join(header) + " |")
        self.line("|" + "|".join("---" for _ in header) + "|")
        for row in rows:
            self.line("| " + " | ".join(str(c) for c in row) + " |")
        self.line()

    def write(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / f"{self.name}.md"
        bpy = sys.modules.get("bpy")   # the Blender line that measured it (FurGen's own benchmark has none)
        where = (f"bpy {bpy.app.version_string}, commit {_commit()}, 2 CPU cores, EEVEE on Mesa llvmpipe (software)"
                 if bpy is not None else f"numpy only, commit {_commit()}, 2 CPU cores")
        head = f"Measured by `{self.command}` on {datetime.date.today().isoformat()}: {where}."
        text = "\n".join([head, ""] + self.lines).rstrip() + "\n"
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path}", file=sys.stderr)
        return path

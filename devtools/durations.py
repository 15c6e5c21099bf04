"""The suite's slowest tests from ``pytest --durations`` logs, before and after, as a Markdown table.

    .venv/bin/python -m devtools.durations --label LABEL LOG [LOG ...] [--label LABEL LOG ...] [--out FILE]

Each ``--label`` starts a group of logs (one per Blender line, say); a log is pytest's output with
its "slowest N durations" section. Writes the table of the tests slowest in any group, with every
group's seconds (and the line's total), to FILE (default benchmarks/results/suite_durations.md).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from .results import RESULTS

LINE = re.compile(r"^\s*([\d.]+)s (call|setup|teardown)\s+(\S.*)$")
TOTAL = re.compile(r"in ([\d.]+)s")


def read(path):
    """{test id: seconds of its call} and the run's total seconds, from one pytest log."""
    text = Path(path).read_text(encoding="utf-8", errors="replace")
    times = {}
    for line in text.splitlines():
        m = LINE.match(line)
        if m and m.group(2) == "call":
            times[m.group(3).strip()] = float(m.group(1))
    totals = TOTAL.findall(text)
    return times, float(totals[-1]) if totals else None


def main(argv=None):
    tokens = list(sys.argv[1:] if argv is None else argv)
    if not tokens or tokens[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if tokens else 2
    out, top, groups = RESULTS / "suite_durations.md", 25, []
    i = 0
    while i < len(tokens):
        if tokens[i] == "--label":
            groups.append((tokens[i + 1], []))
            i += 2
        elif tokens[i] == "--out":
            out, i = Path(tokens[i + 1]), i + 2
        elif tokens[i] == "--top":
            top, i = int(tokens[i + 1]), i + 2
        elif not groups:
            raise SystemExit("durations: a log before any --label")
        else:
            groups[-1][1].append(tokens[i])
            i += 1
    data = []
    for label, logs in groups:
        merged, totals = {}, []
        for log in logs:
            times, total = read(log)
            line = "4.5" if "4.5" in Path(log).name else "5.0"
            for test, t in times.items():
                merged[(line, test)] = t
            totals.append((line, total))
        data.append((label, merged, totals))
    keys = set().union(*(m for _, m, _ in data))
    slowest = sorted(keys, key=lambda k: -max(m.get(k, 0.0) for _, m, _ in data))[:top]
    lines = ["| line | test | " + " | ".join(f"{label} (s)" for label, _, _ in data) + " |",
             "|---|---|" + "---|" * len(data)]
    for line, test in slowest:
        cells = [f"{m[(line, test)]:.0f}" if (line, test) in m else "—" for _, m, _ in data]
        lines.append(f"| {line} | `{test}` | " + " | ".join(cells) + " |")
    totals = "; ".join(f"{label}: " + ", ".join(f"{line} {t:.0f} s" for line, t in tot if t is not None) for label, _, tot in data)
    cmd = "python -m devtools.durations " + " ".join(tokens)
    text = "\n".join([f"Written by `{cmd}` from pytest's `--durations` logs. Whole runs: {totals}.", ""] + lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

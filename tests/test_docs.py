"""The docs tell the truth about figures: every measured table sits in a generated block that is, byte
for byte, the results file its benchmark wrote (``python -m devtools.docs`` refreshes them), and no
measured figure is typed into the prose around them. Their links point at files that exist."""

import re

from conftest import ROOT
from devtools import docs

# A measured figure: a number with three or more decimals (0.854), or a ratio written as one (116×, 0.99×;
# a formula's "1 + 3 × stiffness" has spaces).
FIGURE = re.compile(r"\b\d+\.\d{3,}\b|\b\d+(\.\d+)?×")


def prose(text):
    """The text outside generated blocks, code blocks and inline code."""
    text = docs.BLOCK.sub("", text)
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return re.sub(r"`[^`]*`", "", text)


def test_every_generated_block_is_its_results_file():
    seen = 0
    for doc in docs.documents():
        text = doc.read_text(encoding="utf-8")
        for path, body in docs.blocks(text):
            seen += 1
            assert (ROOT / path).exists(), f"{doc.name}: {path} was never written (run its benchmark)"
            assert body == docs.wanted(path), f"{doc.name}: the block for {path} differs from the file (python -m devtools.docs)"
            before = text[:text.index(f"<!-- generated: {path} -->")].splitlines()[-6:]
            first = (ROOT / path).read_text(encoding="utf-8").splitlines()[0]
            named = re.search(r"python -m (benchmarks|devtools)\.\w+|benchmarks/\w+\.py", first + " ".join(before))
            assert named, f"{doc.name}: nothing names the command that wrote {path}"
    assert seen >= 10


def test_no_measured_figure_is_typed_into_the_prose():
    for doc in docs.documents():
        found = [m.group(0) for m in FIGURE.finditer(prose(doc.read_text(encoding="utf-8")))]
        assert not found, f"{doc.name}: figures outside generated blocks: {found}"


def test_links_point_at_files_that_exist():
    for doc in docs.documents():
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", doc.read_text(encoding="utf-8")):
            assert (doc.parent / target).exists(), f"{doc.name}: {target}"


def test_the_readme_is_for_users():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    headings = re.findall(r"^## (.+)$", text, flags=re.M)
    assert headings[:3] == ["Install", "Quick start", "From a script"], headings
    assert "The two commands" in headings and "Documentation" in headings

"""The docs stay true: every relative link resolves, every results table agrees with its
committed results file, the README stays short and names no stale counts."""

import re

from benchmarks.tables import ROOT, stale

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def test_every_relative_link_resolves():
    broken = []
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+://", target) or target.startswith("mailto:"):
                continue
            path, _, anchor = target.partition("#")
            resolved = (page.parent / path).resolve() if path else page
            if not resolved.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
            elif anchor and resolved.suffix == ".md":
                headings = {re.sub(r"[^a-z0-9 -]", "", h.lower()).strip().replace(" ", "-")
                            for h in re.findall(r"^#+ (.*)$", resolved.read_text(), re.M)}
                if anchor not in headings:
                    broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, broken


def test_every_results_table_agrees_with_its_results_file():
    assert stale() == [], "python -m benchmarks.tables"


def test_the_readme_is_short_and_counts_nothing_by_hand():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert not re.search(r"\d+ passed", readme)  # test counts go stale
    for page in PAGES:
        assert "<!-- table:" not in page.read_text() or page.read_text().count(
            "<!-- table:") == page.read_text().count("<!-- end table -->"), page


def test_the_readme_example_runs_and_does_what_it_says():
    """The README's Python block, run as written: a converged run, then the station alone
    moved and read (a contour of 2K finite pixels, the pose it was moved to)."""
    import numpy as np

    readme = (ROOT / "README.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)```", readme, re.S)
    names: dict = {}
    exec(compile(example, "README.md", "exec"), names)
    assert names["result"]["status"] == "converged" and names["result"]["final_ase"] < 1.0
    scenario = names["scenario"]
    assert names["contour"].shape == (2 * scenario.servo.num_samples,)
    assert np.all(np.isfinite(names["contour"]))
    moved = scenario.initial_pose_array() + (0.05, 0.03, 0.2)
    assert np.allclose(names["pose"], moved, atol=2e-3)

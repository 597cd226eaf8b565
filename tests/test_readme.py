"""README's set-up commands are the ones CI runs."""

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_readme_starts_with_the_two_setup_commands():
    ci = (REPO / ".ci" / "run").read_text().strip().splitlines()
    readme = (REPO / "README.md").read_text()
    block = readme.split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(block) == 2
    assert block[1] in ci, "README's test command must be a line of .ci/run, as written"
    assert block[0].startswith("python3 -m venv .venv && . .venv/bin/activate && pip install . && qvsym ")

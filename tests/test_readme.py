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


def _readme_commands():
    """Every ``qvsym ...`` command of README: lines of its code blocks (fenced or indented,
    ``\\`` continuations joined, comments cut) and inline `qvsym ...` spans."""
    import re

    text = (REPO / "README.md").read_text()
    lines, fenced, joined = [], False, ""
    for raw in text.splitlines():
        if raw.startswith("```"):
            fenced = not fenced
            continue
        line = raw.strip() if fenced or raw.startswith("    ") else ""
        if joined:
            line, joined = joined + " " + line, ""
        if line.endswith("\\"):
            joined = line[:-1].strip()
            continue
        if line.startswith("qvsym "):
            lines.append(line.split("  #")[0].split(" # ")[0].strip())
    lines += re.findall(r"`(qvsym [^`]+)`", text)
    return lines


def _placeholder(command):
    """A command written with placeholders (MODEL, LO:HI, [--quick], a|b) is a pattern, not a run."""
    import re

    return bool(re.search(r"\[|\||\.\.\.|\b[A-Z]{2,}\b|LO:HI", command))


def test_readme_commands_parse_and_name_files_that_exist():
    """Each README command parses with the real parser (options and values as written), and
    every model file it names is in the repository (examples/), so it can be run as written."""
    import shlex

    from qvsym.cli import build_parser
    from qvsym.cli.common import join_negative_values

    commands = [c for c in _readme_commands() if not _placeholder(c)]
    assert len(commands) > 20 and any(c.startswith("qvsym generate examples/") for c in commands)
    parser, bad = build_parser(), []
    for command in commands:
        argv = shlex.split(command)[1:]
        if len(argv) < 2:   # `qvsym map`, `qvsym --help`: a name in the text, not a run
            continue
        try:
            parser.parse_args(join_negative_values(argv))
        except SystemExit:
            bad.append(f"does not parse: {command}")
        bad += [f"{t} does not exist: {command}" for t in argv if t.endswith(".toml") and not (REPO / t).is_file()]
    assert not bad, "\n".join(bad)


def test_readme_shows_the_road_car_example_as_it_is():
    readme = (REPO / "README.md").read_text()
    car = (REPO / "examples" / "road-car-2dof.toml").read_text()
    assert f"```toml\n{car}```" in readme, "README's road car must be examples/road-car-2dof.toml, verbatim"

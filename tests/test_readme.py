"""Every code block of the README runs as it stands, so that a block copied from it works.

- Each ```python block runs on its own: all of them in one fresh interpreter (one JAX start-up),
  each executed in a namespace of its own, so a block that uses a name another block defined
  fails with that NameError, naming the block.
- Each command of a ```bash block (split at `&&`, comments dropped) is an `empowerment ...`
  command, run from a temporary folder by the installed console script and required to exit 0,
  or is on one of two explicit lists of commands not run here, each with its reason: the
  set-up's installs and the suite itself (SETUP), and commands that take minutes (LONG). Any
  other command, and any fence of another language, fails the test: nothing in the README goes
  unchecked by accident.
- The set-up's test command is the one `.ci/run` runs, and docs/index.md and docs/development.md
  show the same two set-up commands; every relative link of the README names a file that exists.

The blocks use settings fast enough for this (about 15 s for the Python blocks and 20 s for the
three commands on the 2-core machine, compiles included).
"""

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)
LANGUAGES = {"python", "bash"}

#: Commands of the set-up block that this test does not run, by their first words.
SETUP = {
    ("python", "-m", "pip", "install"): "an install: the suite runs in the environment .ci/run installed",
    ("python", "-m", "pytest"): "the whole suite, which this test is part of",
}
#: `empowerment` commands that take minutes, if the README shows one: each is tested elsewhere.
LONG = {
    ("empowerment", "reproduce"): "minutes of figures: tests/test_figures.py runs reproduce --quick (slow)",
}


def blocks(language: str) -> list[str]:
    return [body for lang, body in FENCE.findall(README) if lang.strip() == language]


def commands() -> list[list[str]]:
    """Every command of the README's bash blocks, as argument lists, in order, each once."""
    found = []
    for body in blocks("bash"):
        for line in body.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            command = []
            for word in [*words, "&&"]:
                if word == "&&":
                    if command and command not in found:
                        found.append(command)
                    command = []
                else:
                    command.append(word)
    return found


def skipped_because(command: list[str]) -> str | None:
    for table in (SETUP, LONG):
        for prefix, reason in table.items():
            if tuple(command[:len(prefix)]) == prefix:
                return reason
    return None


def setup_block(text: str) -> str:
    """The bash block under a page's "## Set-up: two commands" heading."""
    section = text.split("\n## Set-up: two commands\n", 1)[1].split("\n## ", 1)[0]
    return FENCE.search(section).group(2)


def test_the_readme_has_only_blocks_this_test_runs():
    languages = [lang.strip() for lang, _ in FENCE.findall(README)]
    assert languages and set(languages) <= LANGUAGES, f"fences other than {sorted(LANGUAGES)}: {languages}"
    assert blocks("python") and commands()


def test_every_readme_command_is_run_or_listed():
    for command in commands():
        assert command[0] == "empowerment" or skipped_because(command), (
            f"README command {shlex.join(command)!r} is neither an `empowerment` command nor listed in SETUP")


def test_every_readme_python_block_runs_on_its_own(tmp_path):
    runner = (
        "import json, sys, traceback\n"
        "for i, code in enumerate(json.load(open(sys.argv[1], encoding='utf-8')), 1):\n"
        "    try:\n"
        "        exec(compile(code, f'README python block {i}', 'exec'), {'__name__': '__main__'})\n"
        "    except BaseException:\n"
        "        traceback.print_exc()\n"
        "        sys.exit(f'README python block {i} failed')\n"
        "    print(f'README python block {i} ran', flush=True)\n")
    source = tmp_path / "blocks.json"
    source.write_text(json.dumps(blocks("python")), encoding="utf-8")
    r = subprocess.run([sys.executable, "-c", runner, str(source)], check=False, cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("ran") == len(blocks("python")), r.stdout


def _empowerment() -> str:
    beside = Path(sys.executable).with_name("empowerment")
    found = str(beside) if beside.is_file() else shutil.which("empowerment")
    assert found, "the `empowerment` command is not installed (python -m pip install -e '.[test]')"
    return found


@pytest.mark.parametrize("command", [c for c in commands() if not skipped_because(c)], ids=shlex.join)
def test_readme_command_runs(command, tmp_path):
    r = subprocess.run([_empowerment(), *command[1:]], check=False, cwd=tmp_path, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, f"{shlex.join(command)}: exit {r.returncode}\n{r.stderr[-2000:]}"
    assert r.stdout.strip(), f"{shlex.join(command)} printed nothing"


def test_the_test_command_is_what_ci_runs_and_every_page_agrees():
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    block = setup_block(README)
    assert ci[-1] in block.splitlines(), f".ci/run runs {ci[-1]!r}, which the README's set-up does not show"
    for page in ("docs/index.md", "docs/development.md"):
        assert setup_block((ROOT / page).read_text(encoding="utf-8")) == block, f"{page} shows other set-up commands"


def test_every_relative_link_of_the_readme_exists():
    targets = re.findall(r"\]\(([^)\s]+)\)", README)
    assert targets
    for target in targets:
        path = target.split("#", 1)[0]
        if re.match(r"[a-z]+:", target) or not path:
            continue
        assert (ROOT / path).exists(), f"README links to {target}, which does not exist"

"""The documentation, checked (fast tier): the site builds with ``mkdocs build --strict``
(mkdocs.yml, docs/: no broken link or anchor, every page in the nav); every ``valvesim`` command
line shown in a code block of README.md, CHANGELOG.md or docs/ parses with the CLI's own
argument parser; the cheap ones run and exit 0; the README's links resolve; the README stays
short and holds the commands .ci/run runs, verbatim."""
from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.cli import build_parser

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
README_MAX_LINES = 150
# the commands for a fresh machine: .ci/run runs exactly these, and the README shows them
INSTALL = ("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && "
           ".venv/bin/valvesim run valve_turn_robust")
TEST_COMMANDS = (".venv/bin/python -m pytest", ".venv/bin/python -m pytest -m slow")
# the words a documented command line starts with
VALVESIM = ("valvesim", ".venv/bin/valvesim")
SEPARATORS = {"&&", "||", "|", ";", "&"}
REDIRECTS = {">", ">>", "<", ">&", "&>", "2>"}
# documented command lines cheap enough to run for real (each under a second or two with the
# FMUs built, as .ci/run's install line leaves them; reading only what the repository ships and
# writing nothing but the FMUs a validate may build), run from the repository's root
CHEAP = (
    "valvesim --version",
    "valvesim list",
    "valvesim bench --list",
    "valvesim validate valve_turn",
    "valvesim validate two_mass --set duration=5.0",
    "valvesim info vehicle",
    "valvesim info g500",
    "valvesim skill models/controller/skill.json --demos models/controller/demos",
)
FENCE = re.compile(r"^\s*(`{3,}|~{3,})")
# valvesim at the start of a shell command: of the line (after a prompt), or after && || | ;
# & (environment assignments may stand before it)
COMMAND_START = re.compile(r"(^\s*(\$ )?|&&|\|\||[|;&])\s*([A-Za-z_]\w*=\S*\s+)*"
                           r"(\.venv/bin/)?valvesim(\s|$)")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def documented_files() -> list[Path]:
    """README.md, CHANGELOG.md and every Markdown page of docs/."""
    return [README, REPO / "CHANGELOG.md", *sorted((REPO / "docs").rglob("*.md"))]


def code_lines(text: str):
    """(line number, line) of every line inside a fenced code block of Markdown ``text``, a
    line ending in a backslash joined with the next (its number the first's)."""
    fence, pending, start = None, "", 0
    for n, line in enumerate(text.splitlines(), 1):
        m = FENCE.match(line)
        if fence is None:
            if m:
                fence = m.group(1)
            continue
        if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence) \
                and not line.strip()[len(m.group(1)):].strip():
            fence, pending = None, ""
            continue
        if not pending:
            start = n
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        yield start, pending + line
        pending = ""


def valvesim_commands(line: str) -> list[list[str]]:
    """The argument lists of the valvesim commands on a shell ``line`` (``a && b | c``; a
    ``$ `` prompt, environment assignments and redirections left out; comments dropped).
    Raises ValueError for a line shlex cannot split."""
    if not COMMAND_START.search(line):  # prose in a text block may name valvesim too
        return []
    # the shell's operators stand apart here (`a && b | c`), as the documentation writes them
    tokens = shlex.split(line.strip().removeprefix("$ "), comments=True)
    out, segment = [], []
    for tok in [*tokens, ";"]:
        if tok not in SEPARATORS:
            segment.append(tok)
            continue
        while segment and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", segment[0]):
            segment.pop(0)  # VAR=value before the command
        if segment and segment[0] in VALVESIM:
            args = segment[1:]
            cut = [i for i, a in enumerate(args) if a in REDIRECTS]
            out.append(args[:cut[0]] if cut else args)
        segment = []
    return out


def documented_commands() -> list[tuple[str, list[str]]]:
    """("FILE:LINE: the line", args) of every valvesim command in a code block of the
    documentation."""
    found = []
    for path in documented_files():
        for n, line in code_lines(path.read_text(encoding="utf-8")):
            where = f"{path.relative_to(REPO)}:{n}: {line.strip()}"
            try:
                commands = valvesim_commands(line)
            except ValueError as e:  # an unbalanced quote
                found.append((where, ValueError(str(e))))
                continue
            found.extend((where, args) for args in commands)
    return found


def parse_error(args) -> str | None:
    """What the CLI's parser says against ``args`` (None: it parses; --help and --version,
    which exit 0, parse)."""
    if isinstance(args, Exception):
        return f"shlex: {args}"
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            build_parser().parse_args(args)
    except SystemExit as e:
        if e.code not in (0, None):
            return err.getvalue().strip().splitlines()[-1] if err.getvalue() else f"exit {e.code}"
    return None


def valvesim_argv() -> list[str]:
    """The installed valvesim command beside this interpreter, else the CLI's entry point."""
    script = Path(sys.executable).with_name("valvesim")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "from orchestrator.cli import entry; entry()"]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built with --strict into a temporary folder (the build's output on failure)."""
    out = tmp_path_factory.mktemp("docs") / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "-f", str(REPO / "mkdocs.yml"), "-d", str(out)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=300,
                          check=False)
    # (not --quiet: it hides the warnings from the count that --strict turns into errors)
    problems = [ln for ln in proc.stderr.splitlines() if not ln.startswith("INFO")]
    assert proc.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(problems)
    return out


# ------------------------------------------------------------------------------- the site

@pytest.mark.xdist_group("docs_site")
def test_the_site_builds_strictly_with_the_notebooks_the_figures_and_the_api(site):
    """No warning (a broken link or anchor, a page outside the nav, an absolute link), and the
    pages served from outside docs/ (the notebooks, the figures, the changelog) and the API
    reference are in it."""
    for page in ("index.html", "notebooks/sweeps/index.html", "CHANGELOG/index.html",
                 "api/lib/index.html", "figures/valve_turn.png"):
        assert (site / page).is_file(), page
    figures = sorted(p.name for p in (REPO / "analysis" / "figures").glob("*.png"))
    assert figures == sorted(p.name for p in (site / "figures").glob("*.png"))
    api = (site / "api" / "lib" / "index.html").read_text(encoding="utf-8")
    assert 'id="models.lib.dmp.DMP"' in api  # mkdocstrings rendered the docstrings
    for page in sorted((site / "api").glob("*/index.html")):  # the docstrings' Sphinx roles
        assert not re.search(r":(class|func|meth|mod|attr|exc):<code>",
                             page.read_text(encoding="utf-8")), page


@pytest.mark.xdist_group("docs_site")
def test_the_readmes_links_resolve(site):
    """Every relative link of README.md names a file of the repository, and a link to a docs
    page's anchor names a heading the built page has (the README reads on GitHub, outside the
    site)."""
    bad = []
    for target in LINK.findall(README.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        if path and not (REPO / path).exists():
            bad.append(f"{target}: no file {path}")
        elif anchor and path.startswith("docs/") and path.endswith(".md"):
            page = Path(path[len("docs/"):-len(".md")])
            html = site / (page.parent if page.name == "index" else page) / "index.html"
            if f'id="{anchor}"' not in html.read_text(encoding="utf-8"):
                bad.append(f"{target}: no anchor #{anchor} in {path}")
    assert not bad, "\n".join(bad)


# --------------------------------------------------------------------- the command lines

def test_the_command_lines_are_found_in_shell_lines_and_chains():
    text = ("text\n```sh\n$ valvesim run x --set 'a.b=[1, 2]'  # comment\n"
            "python3 -m venv .venv && .venv/bin/valvesim list | head\n"
            "VAR=1 valvesim info \\\n  g500 > out.txt\n```\n`valvesim run` inline is no block\n"
            "```text\nusage: valvesim run [-h]\n```\n")
    found = [args for _, line in code_lines(text) for args in valvesim_commands(line)]
    assert found == [["run", "x", "--set", "a.b=[1, 2]"], ["list"], ["info", "g500"]]
    assert parse_error(["run"]) and parse_error(["no-such-command"])
    assert parse_error(["--version"]) is None and parse_error(["run", "x"]) is None


def test_every_documented_valvesim_command_line_parses():
    """Each ``valvesim ...`` line in a code block of the README, the changelog and docs/ is
    accepted by orchestrator.cli's argument parser (upper-case placeholders such as OUT or
    RESULTS stand for any value)."""
    commands = documented_commands()
    assert len(commands) > 50, "the documentation's command lines were not found"
    bad = [f"{where}\n    {err}" for where, args in commands
           if (err := parse_error(args)) is not None]
    assert not bad, "command lines the CLI does not accept:\n" + "\n".join(bad)


def test_the_cheap_documented_commands_run_and_exit_0():
    """The documented commands that take a second or so run for real, from the repository's
    root, and exit 0 (each is one the documentation shows)."""
    shown = {" ".join(["valvesim", *args]) for _, args in documented_commands()
             if not isinstance(args, Exception)}
    missing = [c for c in CHEAP if c not in shown]
    assert not missing, f"no longer shown in the documentation: {missing}"
    failed = []
    for command in CHEAP:
        t0 = time.perf_counter()
        proc = subprocess.run([*valvesim_argv(), *shlex.split(command)[1:]], cwd=REPO,
                              capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL, check=False)
        if proc.returncode != 0:
            failed.append(f"{command}: exit {proc.returncode} after "
                          f"{time.perf_counter() - t0:.1f} s\n{proc.stdout[-800:]}"
                          f"{proc.stderr[-800:]}")
    assert not failed, "\n".join(failed)


# ---------------------------------------------------------------------------- the README

def test_the_readme_is_short_and_holds_the_commands_ci_runs():
    """At most 150 lines, with the install line and both test commands verbatim, each on a
    line of its own, as .ci/run runs them."""
    text = README.read_text(encoding="utf-8")
    lines = text.splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    for command in (INSTALL, *TEST_COMMANDS):
        assert command in lines, f"README.md lacks the line: {command}"
        assert command in ci, f".ci/run no longer runs: {command}"

"""The user documents (README.md and docs/*.md) point only at things that exist.

Every relative link and image must resolve to a file; every parameter file, make
target and command they name must exist, and each command's --help must run.  A page
that names a file that is not there fails here, not in a participant's shell.  The
same checks are run on small made-up pages first, so that each can be seen to fail.
"""
import glob
import os
import re
import subprocess
import sys

import pytest

from conftest import ROOT

SCENE_FOLDERS = ("shocktube", "kh", "sedov")
# [text](target) and ![alt](target), with an optional "title"; <img src="target">
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
IMG = re.compile(r"<img\s[^>]*src=\"([^\"]+)\"")
PARAM = re.compile(r"(?<![\w.-])([\w./-]*[\w-]\.param)\b")
INLINE_CODE = re.compile(r"`([^`\n]+)`")
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)
# python -m sph[.module], python ../sph SUBCOMMAND, python benchmarks/x.py, docs/x.py
COMMAND = re.compile(r"python3?\s+(-m\s+sph(?:\.\w+)?|\.\./sph(?:\s+[a-z]+)?"
                     r"|(?:benchmarks|docs)/\w+\.py)")
SUBCOMMANDS = ("compare", "plot", "khmode", "regress")
# words of a lab notebook, not of a user document (who worked when, issue numbers)
DIARY = re.compile(r"session|engineer|time ran out|issue [0-9]", re.IGNORECASE)


def pages(root=ROOT):
    """README.md and every Markdown page under docs/."""
    found = [os.path.join(root, "README.md")]
    found += sorted(glob.glob(os.path.join(root, "docs", "**", "*.md"), recursive=True))
    return [p for p in found if os.path.exists(p)]


def read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def is_relative(target):
    return not re.match(r"[a-z][a-z0-9+.-]*:|#|/", target)


def missing_links(page):
    """Relative link and image targets of `page` that do not exist."""
    text = read(page)
    targets = LINK.findall(text) + IMG.findall(text)
    folder = os.path.dirname(page)
    return sorted({t for t in targets if is_relative(t)
                   and not os.path.exists(os.path.join(folder, t.split("#")[0]))})


def param_exists(name, page, root=ROOT):
    """A named parameter file exists: beside the page, from the project's root, or
    (a bare name, as inside a scene folder) in one of the scene folders."""
    if "/" in name:
        return any(os.path.exists(os.path.normpath(os.path.join(base, name)))
                   for base in (os.path.dirname(page), root))
    return any(os.path.exists(os.path.join(root, f, name)) for f in SCENE_FOLDERS)


def missing_params(page, root=ROOT):
    return sorted({n for n in PARAM.findall(read(page)) if not param_exists(n, page, root)})


def make_targets(root=ROOT):
    """The targets the Makefile defines (rules `a b: ...`, not variables `A := ...`)."""
    targets = set()
    for line in read(os.path.join(root, "Makefile")).splitlines():
        rule = re.match(r"^([\w.-]+(?:\s+[\w.-]+)*)\s*:(?!=)", line)
        if rule:
            targets.update(rule.group(1).split())
    return targets


def code_lines(text):
    """The code of a page: inline `code`, the lines of fenced blocks and of blocks
    indented by four spaces (prose that says "make the references" is no command)."""
    lines = INLINE_CODE.findall(FENCE.sub("", text))
    lines += [ln for block in FENCE.findall(text) for ln in block.splitlines()[1:-1]]
    lines += [ln for ln in text.splitlines() if ln.startswith("    ") and ln.strip()]
    return lines


def named_make_targets(page):
    """The targets of every `make ...` command of `page` (variable settings, options
    and a trailing comment skipped)."""
    named = set()
    for line in code_lines(read(page)):
        command = re.match(r"\s*make\b([^#;&|]*)", line)
        if command:
            named.update(w for w in command.group(1).split()
                         if "=" not in w and not w.startswith("-"))
    return named


def missing_make_targets(page, root=ROOT):
    return sorted(named_make_targets(page) - make_targets(root))


def named_commands(page):
    """The commands of `page` as argument lists to run from the project's root:
    `python ../sph compare` is `python -m sph compare` there."""
    commands = set()
    for found in COMMAND.findall(read(page)):
        words = found.split()
        if words[0] == "../sph":
            words = ["-m", "sph"] + [w for w in words[1:] if w in SUBCOMMANDS]
        commands.add(tuple(words))
    return commands


def diary_lines(page):
    return [line for line in read(page).splitlines() if DIARY.search(line)]


@pytest.mark.parametrize("page", pages(), ids=lambda p: os.path.relpath(p, ROOT))
def test_links_and_images_exist(page):
    assert missing_links(page) == []


@pytest.mark.parametrize("page", pages(), ids=lambda p: os.path.relpath(p, ROOT))
def test_parameter_files_exist(page):
    assert missing_params(page) == []


@pytest.mark.parametrize("page", pages(), ids=lambda p: os.path.relpath(p, ROOT))
def test_make_targets_exist(page):
    assert missing_make_targets(page) == []


@pytest.mark.parametrize("page", pages(), ids=lambda p: os.path.relpath(p, ROOT))
def test_no_diary(page):
    assert diary_lines(page) == []


def test_readme_is_a_first_screen():
    assert len(read(os.path.join(ROOT, "README.md")).splitlines()) <= 200


def all_commands():
    return sorted(set().union(*(named_commands(p) for p in pages())))


@pytest.mark.parametrize("command", all_commands(), ids=" ".join)
def test_named_command_help_runs(command):
    """`--help` needs no compiled build (the tools import none, the run parses first)."""
    result = subprocess.run([sys.executable, *command, "--help"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "usage" in result.stdout.lower()


def test_the_pages_name_the_workflow():
    """The checks above look at something: the pages name the slides' files, targets
    and tools (a pattern that matched nothing would pass every page)."""
    readme = os.path.join(ROOT, "README.md")
    assert {"shocktube.param", "kh3.param", "sedov3.param"} <= set(PARAM.findall(read(readme)))
    assert {"run", "test"} <= named_make_targets(readme)
    commands = set().union(*(named_commands(p) for p in pages()))
    assert {("-m", "sph", "compare"), ("-m", "sph", "plot")} <= commands
    assert any(missing_links(p) == [] and LINK.search(read(p)) for p in pages())


# The checks themselves, on made-up pages: each finds what it is for.

def write_page(folder, text):
    page = folder / "page.md"
    page.write_text(text, encoding="utf-8")
    return str(page)


def test_a_broken_link_and_image_are_found(tmp_path):
    (tmp_path / "here.png").write_bytes(b"")
    page = write_page(tmp_path, "[ok](here.png) ![gone](figs/gone.png) [web](https://x.org) "
                                "[anchor](#top) <img src=\"lost.gif\"> [part](here.png#a)")
    assert missing_links(page) == ["figs/gone.png", "lost.gif"]


def test_a_missing_parameter_file_is_found(tmp_path):
    page = write_page(tmp_path, "run `python ../sph kh.param`, then ../kh/kh9.param "
                                "and sedov/sedov3.param and shocktube_typo.param")
    assert missing_params(page, ROOT) == ["../kh/kh9.param", "shocktube_typo.param"]


def test_a_missing_make_target_is_found(tmp_path):
    page = write_page(tmp_path, "Type `make run`, then `make PYTHON=python3 test` "
                                "and `make regres`, to make the most of it.\n\n"
                                "    make solutions\n\n```\nmake kh-reference  # slow\n```\n")
    assert named_make_targets(page) == {"run", "test", "regres", "solutions", "kh-reference"}
    assert missing_make_targets(page, ROOT) == ["regres"]


def test_commands_are_read_in_the_projects_spelling(tmp_path):
    page = write_page(tmp_path, "python ../sph compare a.txt b.txt\n"
                                "python ../sph shocktube.param\n"
                                "python -m sph.khmode --runs kh\n"
                                "python benchmarks/memory.py --ngrid 32\n")
    assert named_commands(page) == {("-m", "sph", "compare"), ("-m", "sph"),
                                    ("-m", "sph.khmode"), ("benchmarks/memory.py",)}


def test_diary_words_are_found(tmp_path):
    page = write_page(tmp_path, "measured on 2026-12-14\nthe other engineer's runs\n"
                                "see issue 15\nthe session's machine\n")
    assert len(diary_lines(page)) == 3

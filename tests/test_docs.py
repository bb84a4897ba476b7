"""Every ```python block in docs/**/*.md runs; the pages' links, pictures and commands exist.

How the blocks run: per page, in order, in **one namespace per page** (a page reads
top to bottom like a script, so a block may use names defined by an earlier block of
the same page; pages never share names). Each page runs in a fresh temporary folder
(``os.chdir(tmp_path)``), so files a block writes (``out/...``, ``runs/...``) land
there. A block that raises fails the test with the page, the block's number and its
first line in the message.

```bash`` blocks are shell commands (installs, minutes-long benchmarks and trainings);
they are not executed, but every ``python -m MODULE`` they call must be importable and
every ``python FILE.py`` must exist in the repository.
"""

from __future__ import annotations

import importlib.util
import re
import textwrap
import traceback
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
# a fenced block, also inside an indented collapsible note (``??? note``): same indent at both ends
FENCE = re.compile(r"^([ \t]*)```(\w*)[^\n]*\n(.*?)^\1```[ \t]*$", re.MULTILINE | re.DOTALL)
LINK = re.compile(r"\]\(([^)\s]+)\)")
MAX_PNG_BYTES = 300 * 1024


def blocks(page: Path, lang: str) -> list[tuple[int, str]]:
    """``(line number, code)`` of every fenced block of language ``lang`` on ``page``."""
    text = page.read_text()
    return [(text.count("\n", 0, m.start()) + 1, textwrap.dedent(m.group(3)))
            for m in FENCE.finditer(text) if m.group(2) == lang]


def page_id(page: Path) -> str:
    return str(page.relative_to(DOCS))


def test_docs_exist():
    names = {page_id(p) for p in PAGES}
    import mrenvs

    assert "getting_started.md" in names and "network.md" in names
    for task in mrenvs.TASKS:
        assert f"tasks/{task}.md" in names, task


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p, "python")], ids=page_id)
def test_python_blocks_run(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(ROOT))
    namespace: dict = {"__name__": f"docs_{page.stem}"}
    code_blocks = blocks(page, "python")
    for k, (line, code) in enumerate(code_blocks, 1):
        try:
            exec(compile(code, f"{page_id(page)}:block{k}(line {line})", "exec"), namespace)
        except Exception:
            pytest.fail(f"{page_id(page)}, block {k} of {len(code_blocks)} (line {line}: "
                        f"{code.strip().splitlines()[0]!r}) raised:\n{traceback.format_exc()}")


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_links_and_pictures_exist(page: Path):
    """Relative links resolve; pictures are PNGs under 300 KB (committed in docs/img/)."""
    for target in LINK.findall(page.read_text()):
        if re.match(r"^[a-z]+://", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        assert path.exists(), f"{page_id(page)} links to missing {target}"
        if path.suffix == ".png":
            assert path.is_relative_to(DOCS / "img"), target
            assert path.stat().st_size < MAX_PNG_BYTES, (target, path.stat().st_size)
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", target


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p, "bash")], ids=page_id)
def test_shell_commands_name_existing_modules(page: Path):
    for line, code in blocks(page, "bash"):
        for module in re.findall(r"\bpython -m ([\w.]+)", code):
            assert importlib.util.find_spec(module) is not None, (page_id(page), line, module)
        for script in re.findall(r"\bpython ([\w/.-]+\.py)\b", code):
            assert (ROOT / script).exists(), (page_id(page), line, script)


def test_png_pictures_are_small():
    pngs = sorted((DOCS / "img").glob("*.png"))
    assert pngs, "docs/img/ has no pictures"
    for png in pngs:
        assert png.stat().st_size < MAX_PNG_BYTES, (png.name, png.stat().st_size)


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_task_pages_have_the_required_parts(page: Path):
    """Each task page: the sections of the brief, a picture of its own, a measuring command."""
    text = page.read_text()
    for heading in ("## Summary", "## State and dynamics", "## Observation, action, reward",
                    "## Metrics", "## The paper's controller (the expert)", "## What the expert achieves"):
        assert heading in text, (page_id(page), heading)
    assert re.search(rf"\]\(\.\./img/{page.stem}_[\w.-]+\.png\)", text), page_id(page)
    results = text.split("## What the expert achieves", 1)[1].split("\n## ", 1)[0]
    assert "```bash" in results, f"{page_id(page)}: no command that measures the numbers"
    assert re.search(r"\(\d+[a-z]?(, \d+)*\)|eqs?\. \d+", text), f"{page_id(page)}: no equation numbers"


MAX_GIF_BYTES = 1_500_000


def _gen_tables():
    spec = importlib.util.spec_from_file_location("gen_tables", DOCS / "gen_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("task", sorted(p.stem for p in (DOCS / "tasks").glob("*.md")))
def test_task_cards_are_generated_from_the_current_code(task: str):
    """The card (spaces, observation and action tables, configuration defaults) is what
    ``python -m docs.gen_tables`` writes from the code now: a changed layout, bound or
    default fails here until the card is regenerated."""
    gen = _gen_tables()
    text = (DOCS / "tasks" / f"{task}.md").read_text()
    assert gen.render(text, task) == text, f"docs/tasks/{task}.md: stale card, run python -m docs.gen_tables"
    import mrenvs

    layout = mrenvs.parallel_env(task).public.obs_layout
    card = text.split(gen.BEGIN, 1)[1].split(gen.END, 1)[0]
    for name, columns in layout.describe():
        assert f"| `{name}` | {columns} |" in card, (task, name)


def _table(card: str, header: str) -> list[list[str]]:
    """The body rows of the card's table whose header row starts with ``header``, as cells."""
    lines = card.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]])
    return rows


@pytest.mark.parametrize("task", sorted(p.stem for p in (DOCS / "tasks").glob("*.md")))
def test_task_cards_give_units_and_meanings_for_every_field(task: str):
    """Every action column, observation field and configuration key has a unit or a description
    on the card, in Gymnasium's order: description, animation, spaces table, then the action,
    observation, configuration and metrics tables."""
    import dataclasses

    import mrenvs

    gen = _gen_tables()
    text = (DOCS / "tasks" / f"{task}.md").read_text()
    card = text.split(gen.BEGIN, 1)[1].split(gen.END, 1)[0]
    env = mrenvs.parallel_env(task)
    order = [card.index(marker) for marker in ("**", f"../img/{task}_expert.gif", "| action space |",
                                               "| observation space |", "| import |", "**Action**",
                                               "**Observation**", "**Configuration**", "**Metrics**")]
    assert order == sorted(order), task
    actions = _table(card, "| column | name | unit |")
    assert len(actions) == env.sim.task.act_low.shape[-1]
    observations = _table(card, "| field | columns | unit |")
    assert [row[0] for row in observations] == [f"`{n}`" for n in env.public.obs_layout.names]
    for row in actions + observations:  # unit and meaning cells
        assert row[2] and row[5], (task, row)
    config = _table(card, "| key | default | type | description |")
    assert [row[0] for row in config] == [f"`{f.name}`" for f in dataclasses.fields(type(env.task_config))]
    assert all(len(row[3]) > 5 for row in config), (task, [row for row in config if len(row[3]) <= 5])
    metrics = _table(card, "| metric |")
    assert [row[0] for row in metrics] == [f"`{m.key}`" for m in mrenvs.task_entry(task).metrics]


@pytest.mark.parametrize("table", ["OBSERVATION", "CONFIGURATION", "ACTION"])
def test_a_field_without_a_declaration_fails_the_card(table: str, monkeypatch: pytest.MonkeyPatch):
    """The generator (and so ``--check``) refuses a card with an undocumented field."""
    gen = _gen_tables()
    module = gen.declarations("target_enclosing", 0)
    declared = getattr(module, table)
    if table == "ACTION":
        monkeypatch.setattr(module, table, declared[:-1])
    else:
        first = next(iter(declared))
        monkeypatch.setattr(module, table, {k: v for k, v in declared.items() if k != first})
    with pytest.raises(gen.MissingDeclaration):
        gen.card("target_enclosing")


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_task_pages_lead_with_the_card_and_a_summary(page: Path):
    """The card comes right under the title, then the summary; reward, starting state and
    termination have their own sections; the derivations are collapsible notes."""
    gen = _gen_tables()
    text = page.read_text()
    title, rest = text.split("\n", 1)
    assert title.startswith("# ") and rest.lstrip().startswith(gen.BEGIN), page_id(page)
    after_card = rest.split(gen.END, 1)[1]
    headings = re.findall(r"(?m)^## (.*)$", after_card)
    assert headings[0] == "Summary", (page_id(page), headings[:3])
    summary = after_card.split("## Summary", 1)[1].split("\n## ", 1)[0]
    words = len(re.sub(r"\[[^\]]*\]\([^)]*\)|!\[[^\]]*\]\([^)]*\)", " ", summary).split())
    assert words < 450, (page_id(page), words)  # about half a page
    for heading in ("Reward", "Starting state", "Termination and truncation"):
        assert heading in headings, (page_id(page), heading)
    ending = after_card.split("## Termination and truncation\n", 1)[1].split("\n## ", 1)[0]
    assert "**Termination:**" in ending and "**Truncation:**" in ending, page_id(page)
    derivations = ("State and dynamics", "The paper's controller (the expert)", "Departures from the paper")
    for derivation in derivations:
        section = after_card.split(f"## {derivation}\n", 1)[1].lstrip()
        assert section.startswith('??? note "'), (page_id(page), derivation)


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_task_pages_open_with_an_animation_of_the_expert(page: Path):
    text = page.read_text()
    top = text.split("\n## ", 1)[0]
    gif = DOCS / "img" / f"{page.stem}_expert.gif"
    assert f"](../img/{gif.name})" in top, f"{page_id(page)}: no expert GIF above the first section"
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a"), gif.name
    assert gif.stat().st_size < MAX_GIF_BYTES, (gif.name, gif.stat().st_size)


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_task_pages_cite_the_paper_and_state_the_departures(page: Path):
    text = page.read_text()
    assert re.search(r'\*\*Paper:\*\* "[^"]{20,}"', text), f"{page_id(page)}: the paper is not cited by title"
    for heading in ("## Departures from the paper", "## Version history", "## Summary"):
        assert heading in text, (page_id(page), heading)
    assert re.search(r"## The paper's cases?\n", text), f"{page_id(page)}: no section on the paper's case"


def test_the_documentation_site_builds_strictly(tmp_path: Path):
    """``mkdocs build --strict`` (the docs extra): pages, nav, anchors and the API reference."""
    pytest.importorskip("mkdocs", reason="needs the docs extra (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings", reason="needs the docs extra (pip install -e '.[docs]')")
    pytest.importorskip("material", reason="needs the docs extra (pip install -e '.[docs]')")
    import os
    import subprocess
    import sys

    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert (tmp_path / "site" / "api" / "core" / "index.html").is_file()
    for task in sorted(p.stem for p in (DOCS / "tasks").glob("*.md")):
        html = (tmp_path / "site" / "tasks" / task / "index.html").read_text()
        assert f"{task}_expert.gif" in html and "Departures from the paper" in html, task
        assert 'class="arithmatex"' in html, f"{task}: no equation for MathJax"
    # MathJax is served by the site itself, not fetched from a CDN
    assert (tmp_path / "site" / "assets" / "mathjax" / "tex-chtml.js").is_file()
    assert any((tmp_path / "site" / "assets" / "mathjax" / "output" / "chtml" / "fonts").rglob("*.woff"))
    home = (tmp_path / "site" / "index.html").read_text()
    assert "assets/mathjax/tex-chtml.js" in home and "cdn." not in home.lower()
    # the example code is included into the site, not linked out of it
    code = (tmp_path / "site" / "code" / "index.html").read_text()
    assert "Tutorial 4: collect multi-agent data" in code and "--8&lt;--" not in code and "--8<--" not in code


def _site_copy(tmp_path: Path) -> Path:
    """A copy of docs/ and mkdocs.yml, with the code the site reads linked in (for builds of a
    changed site)."""
    import shutil

    copy = tmp_path / "repo"
    copy.mkdir()
    shutil.copytree(DOCS, copy / "docs", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "mkdocs.yml", copy / "mkdocs.yml")
    for name in ("mrenvs", "baselines", "agents", "apps", "examples", "tests", "train.py"):
        if (ROOT / name).exists():
            (copy / name).symlink_to(ROOT / name)
    return copy


@pytest.mark.slow
@pytest.mark.parametrize("dead", ["[a page](no_such_page.md)",
                                  "[an anchor](tasks/dislodging.md#no-such-heading)",
                                  "[outside the site](../examples/02_custom_controller.py)"])
def test_the_strict_build_fails_on_a_dead_link(dead: str, tmp_path: Path):
    """A link to a page, anchor or file the site does not have fails ``mkdocs build --strict``
    (mkdocs.yml's validation levels), naming the link."""
    pytest.importorskip("mkdocs", reason="needs the docs extra (pip install -e '.[docs]')")
    pytest.importorskip("material", reason="needs the docs extra (pip install -e '.[docs]')")
    import os
    import subprocess
    import sys

    copy = _site_copy(tmp_path)
    index = copy / "docs" / "index.md"
    index.write_text(index.read_text() + f"\nSee {dead}.\n")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")]
    out = subprocess.run(cmd, cwd=copy, capture_output=True, text=True, env=env, timeout=600)
    target = dead.split("(", 1)[1].rstrip(")")
    assert out.returncode != 0, f"the strict build passed with {dead}"
    assert target.split("#")[0].split("/")[-1] in out.stdout + out.stderr, out.stderr[-2000:]


def test_results_pages_carry_the_current_reading():
    """docs/RESULTS.md and its task pages hold docs/results/reading.md as
    agents.reporting.results_doc splits it (a task's paragraphs on its page, the rest on the
    main page): an edit of the reading without regenerating the pages would leave them behind."""
    import mrenvs
    from agents.reporting.results_doc import split_reading

    general, per_task = split_reading((DOCS / "results" / "reading.md").read_text(), mrenvs.TASKS)
    results = (DOCS / "RESULTS.md").read_text()
    stale = "is older than its reading: run agents.reporting.results_doc"
    assert general and general in results, f"docs/RESULTS.md {stale}"
    for task, text in per_task.items():
        page = (DOCS / "results" / f"{task}.md").read_text()
        assert text in page, f"docs/results/{task}.md {stale}"


@pytest.mark.parametrize("page", ["RESULTS.md", "STRESS.md"])
def test_results_and_stress_pages_lead_with_the_answer(page: str):
    """The page's first section is the answer (generated from the tables, with their
    intervals), each task's long tables live on a page of their own that the answer links, and
    what stays on the page is short enough to read top to bottom."""
    import mrenvs

    text = (DOCS / page).read_text()
    headings = re.findall(r"^## (.+)$", text, re.MULTILINE)
    assert headings[0] == "The answer", headings
    answer = text.split("## The answer", 1)[1].split("\n## ", 1)[0]
    folder = "results" if page == "RESULTS.md" else "stress"
    for task in mrenvs.TASKS:
        assert f"]({folder}/{task}.md)" in answer, (page, task)
        assert (DOCS / folder / f"{task}.md").is_file()
    assert re.search(r"\[[-\d.e]+, [-\d.e]+\]", answer), f"{page}: no interval in the answer"
    # the words a reader meets outside the collapsed blocks (??? notes) and the code
    shown = "\n".join(line for line in text.splitlines() if not line.startswith("    "))
    assert len(shown.split()) < 4000, (page, len(shown.split()))


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_task_page_equations_are_math_with_their_numbers(page: Path):
    """No equation stays plain text in a code block: a numbered equation is a display
    equation (``$$ ... $$``, typeset by MathJax through pymdownx.arithmatex) whose number is
    its ``\\tag``."""
    text = page.read_text()
    for line, code in blocks(page, "text") + blocks(page, ""):
        assert not re.search(r"^\s*\(\d+[a-z]?(,\s*\d+)*\)", code, re.MULTILINE), \
            f"{page_id(page)}:{line}: a numbered equation in a code block"
    display = re.findall(r"^[ \t]*\$\$\n(.*?)^[ \t]*\$\$", text, re.MULTILINE | re.DOTALL)
    tags = [t for d in display for t in re.findall(r"\\tag\{([^}]*)\}", d)]
    assert len(display) >= 2 and tags, f"{page_id(page)}: no numbered display equation"
    assert all(re.match(r"^[\dA-Z][\w.]*(\s*[,–-]\s*[\dA-Z][\w.]*)*$", t) for t in tags), tags
    assert len(tags) == len(set(tags)), f"{page_id(page)}: an equation number twice: {tags}"


def test_each_papers_known_record_is_on_its_page_in_the_readme_and_in_citation_cff():
    """A reader can find each paper: its DOI (where CITATION.cff knows one) is on the task's
    page and in the README's task table; where none is known, the page says so plainly."""
    yaml = pytest.importorskip("yaml", reason="reading CITATION.cff needs PyYAML (the docs extra)")
    import mrenvs

    references = yaml.safe_load((ROOT / "CITATION.cff").read_text())["references"]
    readme = (ROOT / "README.md").read_text()
    by_task = {task: [r for r in references if f"mrenvs.{task}_v0" in r["notes"]] for task in mrenvs.TASKS}
    for task, refs in by_task.items():
        assert len(refs) == 1, (task, [r["title"] for r in refs])
        ref = refs[0]
        page = (DOCS / "tasks" / f"{task}.md").read_text()
        # the citation leads the summary, the first section under the card
        head = " ".join(page.split("\n## Summary\n", 1)[1].split("\n## ", 1)[0].split())
        row = next(line for line in readme.splitlines() if line.startswith(f"| {task} |"))
        if "doi" in ref:
            assert f"https://doi.org/{ref['doi']}" in head, (task, "DOI not on the page's head")
            assert f"https://doi.org/{ref['doi']}" in row, (task, "DOI not in the README's task table")
        else:
            assert "Not known" in head and "DOI" in head, (task, "the page does not say the DOI is unknown")
            assert "not known" in row, (task, "the README does not say what is unknown")
        for author in ref["authors"]:
            assert "name" in author or {"family-names", "given-names"} <= author.keys(), (task, author)


# Words that belong to the project's development, not to a user: a user has the repository
# and the package, not its tracker, its task descriptions, its work log or its machines.
# Each pattern targets the internal meaning only: a journal's "no. 6", BenchMARL's issue
# "#144", a Gymnasium ``EnvSpec``/``spec.max_episode_steps``, a policy spec string, a
# "Python session" or a "2-core machine" as a hardware description stay legitimate.
INTERNAL_WORDS = {
    "an issue number": re.compile(r"(?<!BenchMARL )\bissues? \d+\b|\(issues? \d|\bthe issue(?:'s)?\b(?! of)"),
    "the developers' task description (spec)": re.compile(
        r"\b(?:the|its|this|our) specs? (?:says?|asks?|requires?|quotes?|wants?|gives?)\b"
        r"|\bpaper or its spec\b|\b(?:paper|task|issue)'s spec\b|\bthe spec[;)]", re.IGNORECASE),
    "a work session": re.compile(
        r"\b(?:this|that|the|an?|earlier|previous|last|next) session\b", re.IGNORECASE),
    "the developers' machine": re.compile(
        r"\bshared\b[^.\n]{0,20}\bmachine\b|\bthe project's [^.\n]{0,12}machine\b|\bthis machine\b",
        re.IGNORECASE),
    "a commit hash as provenance": re.compile(r"\bcommits? \(?[0-9a-f]{7,40}\b|\((?:commit )?[0-9a-f]{7}\)"),
}


def _user_facing_texts() -> list[tuple[str, str]]:
    import ast

    texts = [(str(p.relative_to(ROOT)), p.read_text())
             for p in [*sorted(DOCS.rglob("*.md")), ROOT / "README.md", ROOT / "CHANGELOG.md"]]
    for package in ("mrenvs", "baselines", "agents"):
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                    doc = ast.get_docstring(node, clean=False)
                    if doc:
                        texts.append((f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', 1)}", doc))
    return texts


def _internal_words(text: str) -> list[str]:
    return [f"{what}: {' '.join(text[max(0, m.start() - 40):m.end() + 20].split())!r}"
            for what, pattern in INTERNAL_WORDS.items() for m in pattern.finditer(text)]


@pytest.mark.parametrize(("text", "internal"), [
    ("measured (issue 16)", True), ("that issue 8 quotes", True), ("the issue's `pursuer`", True),
    ('the spec says "within 10 %"', True), ("the paper or its spec, why", True),
    ("on the shared 2-core machine", True), ("The final tree of that session (commit f7a5df3)", True),
    ("Measured on the project's machine", True),
    ("*IEEE Trans.*, no. 6", False), ("BenchMARL issue 144", False), ("its issue #144", False),
    ("`spec.max_episode_steps` is the horizon", False), ("the benchmark's specs (`expert:K=V`)", False),
    ("paste them into a Python session", False), ("on a 2-core machine", False),
    ("the Gymnasium specification", False), ("raises ValueError naming the spec.", False),
])
def test_the_internal_words_patterns_tell_internal_from_legitimate(text: str, internal: bool):
    assert bool(_internal_words(text)) == internal, (text, _internal_words(text))


def test_user_facing_texts_carry_no_internal_words():
    """docs/, README.md, CHANGELOG.md and every docstring of mrenvs, baselines and agents (the
    API reference renders them) say nothing a user cannot follow: no tracker numbers, specs,
    work sessions, development machines or commit hashes as provenance."""
    found = [f"{where}: {hit}" for where, text in _user_facing_texts() for hit in _internal_words(text)]
    assert not found, "internal words in user-facing text:\n" + "\n".join(found)


@pytest.mark.parametrize("fps", [5, 10, 20, 25])
def test_gif_frame_delays_read_back_as_one_over_fps(fps: int, tmp_path: Path):
    """``write_animation`` writes each GIF frame's delay as 1/fps (the GIF stores it in
    hundredths of a second; Pillow reads it back in milliseconds)."""
    pytest.importorskip("imageio", reason="needs the render extra")
    from PIL import Image

    from mrenvs.plotting import write_animation

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (16, 24, 3), dtype=np.uint8) for _ in range(6)]
    path = write_animation(frames, tmp_path / "a.gif", fps=fps)
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames)
        delays = []
        for k in range(gif.n_frames):
            gif.seek(k)
            delays.append(gif.info["duration"])
    assert delays == [1000 / fps] * len(frames), (fps, delays)
    with pytest.raises(ValueError, match="fps"):
        write_animation(frames, tmp_path / "b.gif", fps=0)


@pytest.mark.parametrize("page", sorted((DOCS / "tasks").glob("*.md")), ids=page_id)
def test_the_docs_gifs_play_at_their_frame_rate(page: Path):
    """The committed expert GIFs were written at 10 frames per second: every frame shows for
    100 ms (Pillow merges a repeated frame into one of a multiple of 100 ms)."""
    from PIL import Image

    with Image.open(DOCS / "img" / f"{page.stem}_expert.gif") as gif:
        for k in range(gif.n_frames):
            gif.seek(k)
            delay = gif.info.get("duration", 0)
            assert delay > 0 and delay % 100 == 0, (page.stem, k, delay)


# Run in the page after its load: which images did not load, how many equations MathJax
# typeset (its CommonHTML output is <mjx-container>), once MathJax's typesetting is done.
_PROBE = """<script>window.addEventListener("load", function () {
  var done = function () {
    var broken = Array.from(document.images)
      .filter(function (i) { return !i.complete || i.naturalWidth === 0; })
      .map(function (i) { return i.getAttribute("src"); });
    document.body.setAttribute("data-probe", JSON.stringify({broken: broken,
      images: document.images.length, math: document.querySelectorAll("mjx-container").length,
      errors: document.querySelectorAll("mjx-merror").length,
      title: document.title}));
  };
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    MathJax.startup.promise.then(done);
  } else { done(); }
});</script></body>"""


@pytest.mark.slow
def test_the_built_site_renders_in_a_headless_browser(tmp_path: Path):
    """The home page and every task page of the built site, opened from disk in headless
    Chromium (Debian's ``chromium``): every image loads, the task pages' equations are typeset
    by the site's own MathJax without a TeX error, and a screenshot of each page is drawn."""
    import html
    import json
    import os
    import shutil
    import subprocess
    import sys

    pytest.importorskip("mkdocs", reason="needs the docs extra (pip install -e '.[docs]')")
    pytest.importorskip("material", reason="needs the docs extra (pip install -e '.[docs]')")
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no headless browser: apt-get install chromium to run this check")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    build = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                           cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert build.returncode == 0, build.stderr[-3000:]
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
             "--window-size=1200,1600", "--virtual-time-budget=20000"]
    import mrenvs

    pages = [("index.html", False)] + [(f"tasks/{task}/index.html", True) for task in mrenvs.TASKS]
    for page, needs_math in pages:
        source = site / page
        probe = source.with_name("probe.html")
        probe.write_text(source.read_text().replace("</body>", _PROBE, 1))
        dom = subprocess.run([browser, *flags, "--dump-dom", probe.as_uri()], capture_output=True,
                             text=True, timeout=120).stdout
        found = re.search(r'data-probe="([^"]*)"', dom)
        assert found, f"{page}: the page did not finish loading in the browser"
        result = json.loads(html.unescape(found.group(1)))
        assert result["broken"] == [], f"{page}: images that did not load: {result['broken']}"
        assert "mrenvs" in result["title"], result
        if needs_math:
            assert result["images"] > 0 and result["math"] > 0, f"{page}: {result}"
        assert result["errors"] == 0, f"{page}: {result['errors']} equations MathJax could not typeset"
        shot = tmp_path / (page.replace("/", "_") + ".png")
        subprocess.run([browser, *flags, f"--screenshot={shot}", source.as_uri()], capture_output=True,
                       timeout=120)
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000, page


@pytest.mark.parametrize("task", sorted(p.stem for p in (DOCS / "tasks").glob("*.md")))
def test_starter_files_point_at_the_installed_documentation(task: str):
    """A student has the installed package, not the repository: the starter names
    ``help(mrenvs.<task>_v0)`` and no repository path."""
    path = ROOT / "mrenvs" / "apps" / "assignments" / f"{task}_starter.py"
    if not path.is_file():
        pytest.skip(f"{task} has no exercises (mrenvs/apps/assignments/)")
    starter = path.read_text()
    assert f"help(mrenvs.{task}_v0)" in starter, task
    assert not re.search(r"\b(?:docs|examples|tests)/\w", starter), (task, "a repository path")


def test_one_install_story():
    """README, home page, getting started and the instructors' page install the same way:
    ``.[rl]`` (after the CPU torch) for the main job, ``.[rl,dev]`` for the tests, the wheel
    ``python -m build`` writes for a class without a package index, never ``pip install mrenvs``
    from an index (none serves it)."""
    import tomllib

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    wheel = f"mrenvs-{version}-py3-none-any.whl"
    pages = {name: (ROOT / name).read_text() for name in
             ("README.md", "docs/index.md", "docs/getting_started.md", "docs/instructors.md")}
    for name, text in pages.items():
        assert not re.search(r"pip install mrenvs\b(?![-\w])", text), (name, "installs from an index")
        for wheel_named in re.findall(r"mrenvs-[\d.]+-py3-none-any\.whl", text):
            assert wheel_named == wheel, (name, wheel_named)
    for name in ("README.md", "docs/index.md", "docs/getting_started.md"):
        assert 'pip install torch==2.13.0 && pip install -e ".[rl]"' in pages[name], name
        assert '.[rl,dev]' in pages[name], (name, "no install for the tests")
    for name in ("README.md", "docs/index.md", "docs/instructors.md"):
        assert "python -m build" in pages[name] and wheel in pages[name], name

"""The documentation: the README's promises, the pages' code runs, and the Sphinx site
builds with -W and renders in a real headless Chromium (Debian's /usr/bin/chromium driven
by Playwright, as in test_browser.py; never `playwright install`).

The slow site tests build it with the README's command into docs/_build/html (git-ignored),
unless AMSIP_DOCS_HTML names an existing build to check instead.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
README = REPO / "README.md"
CHROMIUM = Path("/usr/bin/chromium")
BUILD_COMMAND = "sphinx-build -W -b html docs docs/_build/html"
#: The subpackages whose __all__ the API reference documents (with amsip_pin itself).
SUBPACKAGES = (
    "kinematics", "avoidance", "planning", "estimation", "control", "scenarios", "problems", "sim",
)  # fmt: skip
#: Pages whose ```python blocks run, in order, as one script per page.
CODE_PAGES = (
    "getting_started.md",
    "tutorials/urdf_arm.md",
    "tutorials/your_own_loop.md",
    "tutorials/full_pose.md",
    "tutorials/safety_layer.md",
    "tutorials/dask_sweeps.md",
)


def python_blocks(page: Path) -> str:
    """The ```python fenced blocks of a Markdown page, joined (``{code-block}`` ones are
    shown, not run)."""
    return "\n".join(re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M))


# ----- the README ----------------------------------------------------------------------------


def test_readme_is_short():
    assert len(README.read_text().splitlines()) <= 250


def test_readme_shows_the_first_program_and_the_quick_start_of_the_docs():
    readme = README.read_text()
    program = (DOCS / "first_program.py").read_text().splitlines()
    body = "\n".join(program[2:])  # without the docstring and the blank line after it
    assert body in readme
    assert len(program) <= 20
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)```", quick, flags=re.S)
    assert len(commands) == 2
    getting_started = (DOCS / "getting_started.md").read_text()
    assert all(c in getting_started for c in commands)
    assert BUILD_COMMAND in readme


def test_readme_links_are_relative_and_exist():
    links = re.findall(r"\]\(([^)#\s]+)", README.read_text())
    local = [link for link in links if not re.match(r"[a-z]+://", link)]
    assert len(local) >= 15, local
    missing = [link for link in local if not (REPO / link).exists()]
    assert not missing, missing


def test_pending_pages_are_not_in_the_build():
    """Pages of features still being built are excluded until they land (conf.py)."""
    for page in _docs_ext().PENDING_PAGES:
        name = page.removesuffix(".md").split("/")[-1]
        toctree = (DOCS / page).parent / "index.md"
        assert re.search(rf"^{name}$", toctree.read_text(), flags=re.M) is None, page


# ----- the pages' code -----------------------------------------------------------------------


def _run_script(code: str, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    script = cwd / "page.py"
    script.write_text(code)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, str(script)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.mark.slow
def test_first_program_runs(tmp_path):
    out = _run_script((DOCS / "first_program.py").read_text(), tmp_path, 240)
    assert out.returncode == 0, out.stderr
    assert "mean AMSIP" in out.stdout and (tmp_path / "first_run.npz").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("page", CODE_PAGES)
def test_page_code_runs(page, tmp_path):
    code = python_blocks(DOCS / page)
    assert code.strip(), page
    out = _run_script(code, tmp_path, 300)
    assert out.returncode == 0, out.stderr[-3000:]


# ----- the site ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def site() -> Path:
    """The built HTML folder: AMSIP_DOCS_HTML, or a build with the README's command."""
    given = os.environ.get("AMSIP_DOCS_HTML")
    if given:
        html = Path(given).resolve()
        assert (html / "index.html").is_file(), f"AMSIP_DOCS_HTML={given}: no index.html"
        return html
    pytest.importorskip("sphinx_gallery", reason="the docs extra: pip install -e '.[docs]'")
    before = _untracked()
    out = subprocess.run(
        [sys.executable, "-m", "sphinx", *BUILD_COMMAND.split()[1:]],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert out.returncode == 0, (out.stdout[-3000:], out.stderr[-5000:])
    # the build writes only into docs/_build and the gallery's folder (both git-ignored)
    assert _untracked() - before == set()
    return REPO / "docs" / "_build" / "html"


def _untracked() -> set[str]:
    """Files of the checkout that git neither tracks nor ignores (empty outside a clone)."""
    res = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    return {line[3:] for line in res.stdout.splitlines() if line.startswith("??")}


@pytest.mark.slow
def test_every_public_name_is_in_the_inventory(site):
    from sphinx.util.inventory import InventoryFile

    import amsip_pin

    with open(site / "objects.inv", "rb") as f:
        inv = InventoryFile.load(f, "", os.path.join)
    names = set()
    for entries in inv.data.values() if hasattr(inv, "data") else inv.values():
        names.update(entries)
    wanted = [f"amsip_pin.{n}" for n in amsip_pin.__all__]
    for sub in SUBPACKAGES:
        module = getattr(amsip_pin, sub)
        wanted += [f"amsip_pin.{sub}"] + [f"amsip_pin.{sub}.{n}" for n in module.__all__]
    missing = [n for n in wanted if n not in names]
    assert not missing, missing


@pytest.mark.slow
def test_generated_pages_follow_the_code(site):
    from dataclasses import fields

    from amsip_pin.apps.cli import build_parser
    from amsip_pin.sim.settings import SimSettings

    settings = (site / "reference" / "settings.html").read_text()
    for f in fields(SimSettings):
        assert (
            f'<code class="docutils literal notranslate"><span class="pre">{f.name}</span>'
            in settings
        ), f.name
    cli = (site / "reference" / "cli.html").read_text()
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in sub.choices:
        assert f"amsip-pin {name}" in cli, name
    bench = (site / "benchmarks.html").read_text()
    assert "Intel" in bench or "cores" in bench


def _docs_ext():
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import amsip_docs
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    return amsip_docs


def _quick() -> bool:
    return os.environ.get("AMSIP_DOCS_QUICK", "") not in ("", "0")


def test_gallery_runs_what_needs_no_server():
    ext = _docs_ext()
    examples = sorted((REPO / "examples").glob("*.py"))
    run = {p.name for p in examples if ext.executed(p, quick=False)}
    assert "fig07_meshcat_view.py" not in run and "tutorial_02_live_view.py" not in run
    assert {p.name for p in examples} - run == {
        "fig07_meshcat_view.py",
        "tutorial_02_live_view.py",
    } | {p.name for p in examples if "mujoco" in p.name}
    quick = {p.name for p in examples if ext.executed(p, quick=True)}
    assert quick < run and any(n.startswith("fig") for n in quick)


@pytest.mark.slow
def test_gallery_pages_carry_their_figures(site):
    ext = _docs_ext()
    scripts = sorted((REPO / "examples").glob("fig*.py"))
    assert len(scripts) >= 17
    for script in scripts:
        html = (site / "auto_examples" / f"{script.stem}.html").read_text()
        images = re.findall(r'<img[^>]+src="(\.\./_images/sphx_glr_[^"]+\.png)"', html)
        if not ext.executed(script, _quick()):
            if script.stem in ext.PICTURES:  # not run: its kept picture instead
                assert re.search(r'<img[^>]+src="\.\./_images/[^"]+\.png"', html), script.name
            continue
        assert images, script.name
        folder = site / "auto_examples"
        assert all((folder / src).stat().st_size > 1000 for src in images), script.name


IMAGES_JS = """async () => {
    const imgs = Array.from(document.images);
    imgs.forEach(i => { i.loading = 'eager'; });
    await Promise.all(imgs.map(i => i.complete ? null : new Promise(r => {
        i.addEventListener('load', r); i.addEventListener('error', r); })));
    return imgs.map(i => [i.getAttribute('src'), i.naturalWidth]);
}"""


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not CHROMIUM.exists():
        pytest.skip("/usr/bin/chromium is absent (CI installs the Debian package chromium)")
    from playwright.sync_api import sync_playwright

    home = tmp_path_factory.mktemp("chromium-home")
    env = {
        "XDG_CONFIG_HOME": str(home / "config"),
        "XDG_CACHE_HOME": str(home / "cache"),
        "HOME": str(home),
        "PATH": "/usr/bin:/bin",
    }
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, env=env)
        yield b
        b.close()


@pytest.mark.slow
@pytest.mark.parametrize(
    "page, needle",
    [
        ("index.html", "avoidance manipulability"),
        ("tutorials/urdf_arm.html", "Your own arm from a URDF"),
        ("auto_examples/fig10_first_order.html", "Fig. 10"),
        ("paper/equations.html", "avoidance matrix"),
    ],
)
def test_page_renders_in_chromium(site, browser, page, needle):
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = ctx.new_page()
    problems: list[str] = []
    pg.on("console", lambda m: problems.append(m.text) if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: problems.append(str(e)))
    pg.on("requestfailed", lambda r: problems.append(f"failed: {r.url}"))
    try:
        pg.goto((site / page).as_uri(), wait_until="load")
        images = pg.evaluate(IMAGES_JS)
        if page.startswith("auto_examples/fig"):  # fig10 runs in quick mode too
            assert any("sphx_glr_" in src for src, _ in images), images
        if "equations" in page:
            pg.wait_for_function("() => document.querySelectorAll('mjx-container').length > 5")
        text = pg.inner_text("article")
    finally:
        ctx.close()
    assert needle in text
    broken = [src for src, width in images if width == 0]
    assert not broken, broken
    assert not problems, problems

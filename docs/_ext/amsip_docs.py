"""The generated parts of the amsip_pin documentation (a Sphinx extension).

- ``.. amsip-api:: MODULE``: every name in ``MODULE.__all__`` through autodoc. An object that
  a module earlier in `API_MODULES` already documents (a re-export) gets a short entry that
  links to it, so every public name is in the object inventory once under each module that
  exports it, without duplicate descriptions.
- ``.. simsettings-fields::``: the table of `SimSettings` fields from the dataclass fields'
  metadata (``_f(default, help)``) and their `amsip-pin simulate` flags from the parser.
- ``.. cli-reference::``: every `amsip-pin` command and its arguments from
  `amsip_pin.apps.cli.build_parser`.
- ``.. bench-tables:: PATH``: the benchmark page's tables from an `amsip-pin bench --json`
  file kept in the repository.
- The gallery's callables: which scripts run (`gallery_pattern`), their flags
  (`gallery_argv`: the figure scripts write into a temporary folder, never the source tree)
  and `png_scraper`, which puts the PNG files a script wrote on its gallery page.
"""

from __future__ import annotations

import argparse
import atexit
import dataclasses
import inspect
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

#: The modules of the API reference, in the order that decides where a re-exported object
#: is documented in full (the first module that exports it).
API_MODULES = (
    "amsip_pin",
    "amsip_pin.kinematics",
    "amsip_pin.avoidance",
    "amsip_pin.planning",
    "amsip_pin.estimation",
    "amsip_pin.control",
    "amsip_pin.scenarios",
    "amsip_pin.sim",
)

#: Tutorial pages of features being built elsewhere: written (one file each) once the feature
#: lands, then added to tutorials/index.md's toctree and removed from here. Listed so that a
#: page dropped into docs/ early does not break the build (an orphan page would warn).
PENDING_PAGES = ()

# ----- the gallery --------------------------------------------------------------------------

#: Scripts that need a server, a display or a browser: listed in the gallery, never run.
NOT_EXECUTED = ("fig07_meshcat_view", "tutorial_02_live_view", "mujoco")
#: A kept picture (under docs/) of what a script that is not run shows: on its page and as its
#: gallery thumbnail.
PICTURES = {
    "fig07_meshcat_view": "img/meshcat.png",
    "tutorial_02_live_view": "img/meshcat.png",
}
#: Quick mode (``AMSIP_DOCS_QUICK=1``): only these run.
QUICK_EXECUTED = ("fig04_", "fig10_", "fig16_", "tutorial_01_", "tutorial_03_", "tutorial_04_")
#: Fast flags of the tutorials in quick mode (the figure scripts have no length flag).
QUICK_FLAGS = {
    "tutorial_01_amsi_two_arms": ["--samples", "200"],
    "tutorial_03_custom_scenario": ["--duration-s", "2.0"],
    "tutorial_04_settings_and_run_files": ["--duration-s", "0.6"],
}


def gallery_pattern(quick: bool) -> str:
    """sphinx-gallery's `filename_pattern`: the scripts that are executed (a regex searched
    in each script's path)."""
    never = "|".join(re.escape(n) for n in NOT_EXECUTED)
    if quick:
        only = "|".join(re.escape(n) for n in QUICK_EXECUTED)
        return rf"[\\/](?!.*({never}))({only})[^\\/]*\.py$"
    return rf"[\\/](?![^\\/]*({never}))[^\\/]+\.py$"


def executed(path: str | Path, quick: bool) -> bool:
    """Whether the gallery build runs the script at `path`."""
    return re.search(gallery_pattern(quick), str(Path(path).resolve())) is not None


def _quick() -> bool:
    return os.environ.get("AMSIP_DOCS_QUICK", "") not in ("", "0")


_OUT = Path(tempfile.mkdtemp(prefix="amsip-docs-gallery-"))
#: Such a folder (of this build or an earlier one) and a script's subfolder, in its output.
_OUT_PATH = re.compile(
    re.escape(str(_OUT.parent)) + r"[\\/]amsip-docs-gallery-[^\\/\s]+[\\/][^\\/\s]+[\\/]"
)
atexit.register(shutil.rmtree, _OUT, ignore_errors=True)


def _out_dir(src_file: str) -> Path:
    return _OUT / Path(src_file).stem


def gallery_argv(gallery_conf: dict, script_vars: dict) -> list[str]:
    """The command-line flags of a gallery script (sphinx-gallery's `reset_argv`)."""
    src = script_vars["src_file"]
    stem = Path(src).stem
    if stem.startswith("fig"):
        out = _out_dir(src)
        out.mkdir(parents=True, exist_ok=True)
        return ["--out", str(out)]
    flags = list(QUICK_FLAGS.get(stem, [])) if _quick() else []
    if '"--out"' in Path(src).read_text():  # a tutorial's figure file: not into examples/
        out = _out_dir(src)
        out.mkdir(parents=True, exist_ok=True)
        flags += ["--out", str(out / f"{stem}.png")]
    return flags


def png_scraper(block: Any, block_vars: dict, gallery_conf: dict, **kwargs: Any) -> str:
    """The PNG files a figure script wrote into its output folder, onto its gallery page
    (the scripts save and close their figures, so the matplotlib scraper sees none)."""
    from sphinx_gallery.scrapers import figure_rst

    out = _out_dir(block_vars["src_file"])
    seen = block_vars.setdefault("amsip_seen_png", set())
    images = []
    for png in sorted(out.glob("*.png")) if out.is_dir() else []:
        if png.name in seen:
            continue
        seen.add(png.name)
        target = Path(next(block_vars["image_path_iterator"]))
        shutil.copyfile(png, target)
        images.append(target)
    return figure_rst(images, gallery_conf["src_dir"]) if images else ""


# ----- docstrings, gallery titles -------------------------------------------------------------

_LITERAL = re.compile(r"``.*?``")


def _escape_bars(line: str) -> str:
    """``|x|`` (a norm) outside inline literals, as text rather than a substitution."""
    parts = _LITERAL.split(line)
    literals = _LITERAL.findall(line)
    out = parts[0].replace("|", r"\|")
    for lit, part in zip(literals, parts[1:], strict=True):
        out += lit + part.replace("|", r"\|")
    return out


def process_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """The docstrings are plain text with formulas: ``|x|`` is a norm, not a reStructuredText
    substitution. Literal blocks (after ``::``) are left as they are."""
    literal_indent: int | None = None
    for i, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if line.strip() and indent <= literal_indent:
                literal_indent = None
            else:
                continue
        lines[i] = _escape_bars(line)
        if line.rstrip().endswith("::"):
            literal_indent = indent


_GALLERY_LABEL = re.compile(r"(\.\. _sphx_glr_auto_examples_[^\n]+\.py:\n\n)([^\n]+)\n(?![=\-~^])")


def gallery_titles(app, docname: str, source: list[str]) -> None:
    """A title for each gallery page: the script's one-line docstring (the examples keep
    their docstrings to one line, which sphinx-gallery would leave untitled)."""
    if not docname.startswith("auto_examples/") or docname.endswith("index"):
        return

    stem = docname.split("/")[-1]

    def title(m: re.Match) -> str:
        text = m.group(2).strip().rstrip(".")
        head = f"{m.group(1)}{text}\n{'=' * len(text)}\n"
        if stem in PICTURES:
            head += (
                f"\n.. figure:: /{PICTURES[stem]}\n   :alt: {text}\n\n"
                f"   What the script shows, from a screenshot kept in ``docs/{PICTURES[stem]}``:"
                " the script needs a MeshCat server and a browser, so it is not run when this"
                " site is built.\n"
            )
        return head

    source[0] = _GALLERY_LABEL.sub(title, source[0], count=1)
    # a figure script prints the file it wrote: show the path a user's run writes
    # (the default --out results), not the build's temporary folder
    source[0] = _OUT_PATH.sub("results/", source[0])


def picture_thumbnails(app) -> None:
    """The gallery thumbnails of the scripts that are not run: their kept picture, scaled
    (after sphinx-gallery has written the gallery; it keeps an existing thumbnail)."""
    from sphinx_gallery.utils import scale_image

    conf = app.config.sphinx_gallery_conf
    thumbs = Path(app.srcdir) / conf.get("gallery_dirs", "auto_examples") / "images" / "thumb"
    if not thumbs.is_dir():
        return
    for stem, picture in PICTURES.items():
        width, height = conf.get("thumbnail_size", (400, 280))
        scale_image(
            str(Path(app.srcdir) / picture),
            str(thumbs / f"sphx_glr_{stem}_thumb.png"),
            width,
            height,
        )


# ----- the API reference --------------------------------------------------------------------


def _import(name: str):
    import importlib

    return importlib.import_module(name)


def _canonical() -> dict[int, str]:
    """id(object) -> the module whose page documents it in full."""
    where: dict[int, str] = {}
    for mod_name in API_MODULES:
        mod = _import(mod_name)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                where.setdefault(id(obj), mod_name)
    return where


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "function"
    return "data"


def _attr_doc(mod_name: str, name: str) -> list[str]:
    """The ``#:`` comment of `name` in the package `mod_name` or in the module of it that
    defines it (a re-exported constant keeps its comment)."""
    import pkgutil

    from sphinx.pycode import ModuleAnalyzer

    mod = _import(mod_name)
    candidates = [mod_name]
    if hasattr(mod, "__path__"):
        candidates += [m.name for m in pkgutil.iter_modules(mod.__path__, mod_name + ".")]
    for candidate in candidates:
        try:
            docs = ModuleAnalyzer.for_module(candidate).find_attr_docs()
        except Exception:  # noqa: BLE001 - a module without source: no comment
            continue
        if ("", name) in docs:
            return [line for line in docs[("", name)] if line.strip()]
    return []


def _data_lines(mod_name: str, name: str, obj: Any) -> list[str]:
    """A ``py:data`` entry for a constant: its value and its ``#:`` comment (autodoc would
    show the docstring of the value's type, e.g. float's, when the comment is elsewhere)."""
    value = repr(obj)
    if len(value) > 120:
        value = value[:117] + "..."
    lines = [f".. py:data:: {name}", f"   :module: {mod_name}", f"   :value: {value}", ""]
    return lines + [f"   {line}" for line in _attr_doc(mod_name, name)]


class AliasDirective(SphinxDirective):
    """``.. amsip-alias:: NAME KIND TARGET``: NAME is the same object as TARGET, documented
    elsewhere. NAME enters the object inventory as an alias (so a short cross-reference to
    the object resolves to TARGET, not ambiguously)."""

    required_arguments = 3

    def run(self) -> list[nodes.Node]:
        full, kind, target = self.arguments
        objtype = {"class": "class", "exception": "exception", "function": "function"}[kind]
        role = {"class": "class", "exception": "exc", "function": "func"}[kind]
        node_id = full
        para = nodes.paragraph(ids=[node_id])
        self.env.get_domain("py").note_object(full, objtype, node_id, aliased=True, location=self)
        text = f"``{full}``: the same {kind} as :py:{role}:`{target}`."
        container = nodes.container()
        self.state.nested_parse(StringList([text], source="<amsip-alias>"), 0, container)
        para += container.children[0].children
        return [para]


class ApiDirective(SphinxDirective):
    """``.. amsip-api:: MODULE``: every name of ``MODULE.__all__`` (module docstring)."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        mod_name = self.arguments[0]
        mod = _import(mod_name)
        canonical = _canonical()
        lines: list[str] = []
        for name in mod.__all__:
            obj = getattr(mod, name)
            kind = _kind(obj)
            full = f"{mod_name}.{name}"
            home = canonical.get(id(obj), mod_name)
            if kind == "data":
                lines += _data_lines(mod_name, name, obj)
            elif home == mod_name:
                lines += [f".. auto{kind}:: {full}"]
                if kind != "function":
                    lines += ["   :members:", "   :show-inheritance:"]
            else:
                lines += [f".. amsip-alias:: {full} {kind} {home}.{name}"]
            lines.append("")
        node = nodes.container()
        nested_parse_with_titles(
            self.state, StringList(lines, source=f"<amsip-api {mod_name}>"), node
        )
        return node.children


# ----- SimSettings fields, the CLI ----------------------------------------------------------


def _rst_table(header: list[str], rows: list[list[str]], widths: str | None = None) -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", "   :class: amsip-table"]
    if widths:
        lines.append(f"   :widths: {widths}")
    lines.append("")
    for row in [header, *rows]:
        first = True
        for cell in row:
            text = cell if cell.strip() else "\u2013"
            lines.append(("   * - " if first else "     - ") + text)
            first = False
    lines.append("")
    return lines


def _literal(text: Any) -> str:
    s = str(text)
    return f"``{s}``" if s else ""


def _escape(text: str) -> str:
    return re.sub(r"([*`|_\\])", r"\\\1", text)


def simulate_parser() -> argparse.ArgumentParser:
    from amsip_pin.apps.cli import build_parser

    return _subparsers(build_parser())["simulate"]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def settings_rows() -> list[list[str]]:
    """One row per `SimSettings` field: name, type, default, flag, help."""
    from amsip_pin.sim.settings import SimSettings

    flags = {a.dest: a.option_strings[0] for a in simulate_parser()._actions if a.option_strings}
    rows = []
    for f in dataclasses.fields(SimSettings):
        if f.default is not dataclasses.MISSING:
            default = f.default
        else:
            default = f.default_factory()  # type: ignore[misc]
        if hasattr(default, "to_dict"):
            default = default.to_dict()
        shown = json.dumps(default) if isinstance(default, dict) else repr(default)
        rows.append(
            [
                f"``{f.name}``",
                _literal(f.type),
                _literal(shown),
                _literal(flags.get(f.name, "")),
                _escape(f.metadata.get("help", "")),
            ]
        )
    return rows


class SettingsDirective(SphinxDirective):
    """``.. simsettings-fields::``: the fields of `SimSettings` (module docstring)."""

    def run(self) -> list[nodes.Node]:
        lines = _rst_table(
            ["field", "type", "default", "flag", "meaning"], settings_rows(), "14 10 10 14 52"
        )
        node = nodes.container()
        self.state.nested_parse(StringList(lines, source="<simsettings-fields>"), 0, node)
        return node.children


def _action_row(action: argparse.Action) -> list[str] | None:
    if isinstance(action, argparse._HelpAction):
        return None
    name = ", ".join(action.option_strings) if action.option_strings else action.dest
    if action.choices and not isinstance(action, argparse._SubParsersAction):
        value = " | ".join(str(c) for c in action.choices)
    elif action.nargs == 0:
        value = "(flag)"
    else:
        value = action.metavar or (action.dest.upper() if action.option_strings else "")
        if action.nargs in ("+", "*"):
            value = f"{value} ..."
    default = "" if action.default in (None, False, argparse.SUPPRESS) else action.default
    return [
        _literal(name),
        _literal(value),
        _literal(default),
        _escape((action.help or "").replace("%%", "%")),
    ]


def cli_lines() -> list[str]:
    """reStructuredText of every `amsip-pin` command (one section each)."""
    from amsip_pin.apps.cli import build_parser

    parser = build_parser()
    lines = [_escape(parser.description or ""), ""]
    for title, help_, sub in _commands(parser, "amsip-pin"):
        lines += [title, "-" * len(title), "", _escape(help_), ""]
        usage = " ".join(sub.format_usage().split())
        lines += [".. code-block:: text", "", "   " + usage.removeprefix("usage: "), ""]
        rows = [r for r in (_action_row(a) for a in sub._actions) if r]
        if rows:
            lines += _rst_table(["argument", "value", "default", "meaning"], rows, "22 22 12 44")
    return lines


def _commands(parser: argparse.ArgumentParser, prefix: str):
    """(title, help, parser) of every command under `parser`, a command's own actions
    (``amsip-pin problems list``) after it."""
    helps: dict[str, str] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
    for name, sub in _subparsers(parser).items():
        yield f"{prefix} {name}", helps.get(name, ""), sub
        yield from _commands(sub, f"{prefix} {name}")


class CliDirective(SphinxDirective):
    """``.. cli-reference::``: every `amsip-pin` command (module docstring)."""

    def run(self) -> list[nodes.Node]:
        node = nodes.section()
        nested_parse_with_titles(
            self.state, StringList(cli_lines(), source="<cli-reference>"), node
        )
        return node.children


# ----- the layout -----------------------------------------------------------------------------


def _first_sentence(doc: str) -> str:
    text = " ".join(doc.split("\n\n")[0].split())
    m = re.search(r"\.(\s|$)", text)
    return text[: m.start() + 1] if m else text


def layout_rows(package: str = "amsip_pin") -> list[list[str]]:
    """One row per module file of `package`: its path and the first sentence of its docstring
    (read with `ast`, nothing imported)."""
    import ast

    root = Path(_import(package).__file__).parent
    rows = []
    for path in sorted(
        root.rglob("*.py"),
        key=lambda p: (p.parent.relative_to(root).parts, p.name != "__init__.py", p.name),
    ):
        rel = path.relative_to(root.parent).as_posix()
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        rows.append([f"``{rel}``", _escape(_first_sentence(doc))])
    return rows


class LayoutDirective(SphinxDirective):
    """``.. amsip-layout:: [PACKAGE]``: every module of the package (amsip_pin, or another
    importable one such as the clone's ``benchmarks``) with its docstring's first sentence."""

    optional_arguments = 1

    def run(self) -> list[nodes.Node]:
        rows = layout_rows(*self.arguments)
        lines = _rst_table(["module", "what it is"], rows, "35 65")
        node = nodes.container()
        self.state.nested_parse(StringList(lines, source="<amsip-layout>"), 0, node)
        return node.children


# ----- benchmarks -----------------------------------------------------------------------------


class BenchDirective(SphinxDirective):
    """``.. bench-tables:: PATH``: the tables of an `amsip-pin bench --json` file."""

    required_arguments = 1
    option_spec = {"only": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        import bench_page

        rel, path = self.env.relfn2path(self.arguments[0])
        self.env.note_dependency(rel)
        data = json.loads(Path(path).read_text())
        lines = bench_page.rst_lines(data)
        node = nodes.section()
        nested_parse_with_titles(self.state, StringList(lines, source=str(path)), node)
        return node.children


def setup(app) -> dict:
    app.add_directive("amsip-api", ApiDirective)
    app.add_directive("amsip-alias", AliasDirective)
    app.connect("source-read", gallery_titles)
    app.connect("builder-inited", picture_thumbnails, priority=900)
    app.add_directive("simsettings-fields", SettingsDirective)
    app.add_directive("cli-reference", CliDirective)
    app.add_directive("bench-tables", BenchDirective)
    app.add_directive("amsip-layout", LayoutDirective)
    app.connect("autodoc-process-docstring", process_docstring, priority=100)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

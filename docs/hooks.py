"""MkDocs hooks.

* Render the reST roles of the package's docstrings (``:class:`X```) as code: the
  docstrings of ``stickslip`` are prose written for Sphinx-style roles; mkdocstrings
  renders them as Markdown, which leaves ``:class:`` in front of the code span. The
  hook drops the role prefix from the rendered HTML of the API pages.
* The benchmark suite's leaderboard (``docs/benchmark/leaderboard.md``) is a generated
  file that may not exist yet: when it exists it gets a nav entry after the suite's
  page, and when it does not, links to it are rendered as plain text, so that
  ``mkdocs build --strict`` passes either way.
"""

import re
from pathlib import Path

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const):(<code>)")
LEADERBOARD = "benchmark/leaderboard.md"
_LINK = re.compile(r"\[([^\]]+)\]\((?:\.\./)?" + re.escape(LEADERBOARD) + r"\)")


def _leaderboard_exists(config) -> bool:
    return (Path(config["docs_dir"]) / LEADERBOARD).is_file()


def _mentions(nav, target: str) -> bool:
    if isinstance(nav, str):
        return nav == target
    if isinstance(nav, dict):
        return any(_mentions(v, target) for v in nav.values())
    if isinstance(nav, list):
        return any(_mentions(v, target) for v in nav)
    return False


def on_config(config):
    nav = config.get("nav")
    if nav is None or not _leaderboard_exists(config) or _mentions(nav, LEADERBOARD):
        return config
    entry = {"Benchmark leaderboard": LEADERBOARD}
    at = next((i + 1 for i, item in enumerate(nav) if _mentions(item, "suite.md")), len(nav))
    nav.insert(at, entry)
    return config


def on_page_markdown(markdown, page, config, files):
    if not _leaderboard_exists(config):
        markdown = _LINK.sub(r"\1 (`docs/" + LEADERBOARD + "`, not generated yet)", markdown)
    return markdown


def on_page_content(html, page, config, files):
    if page.file.src_uri.startswith("api/"):
        return _ROLE.sub(r"\1", html)
    return html

"""MkDocs hook: render the reST roles of the package's docstrings (``:class:`X```) as code.

The docstrings of ``stickslip`` are prose written for Sphinx-style roles; mkdocstrings
renders them as Markdown, which leaves ``:class:`` in front of the code span. This hook
drops the role prefix from the rendered HTML of the API pages.
"""

import re

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const):(<code>)")


def on_page_content(html, page, config, files):
    if page.file.src_uri.startswith("api/"):
        return _ROLE.sub(r"\1", html)
    return html

"""mkdocs hook: serve files that live outside docs/ without committing copies of them.

- ``analysis/figures/*.png`` become ``figures/NAME.png`` in the site (the committed figures
  that the experiment pages show);
- ``analysis/notebooks/*.ipynb`` become ``notebooks/NAME.ipynb`` (rendered by mkdocs-jupyter,
  not executed); with ``VALVESIM_DOCS_NOTEBOOKS=OUT/notebooks`` the executed copies that
  ``valvesim figures OUT`` wrote are rendered instead, their figures in the pages;
- ``CHANGELOG.md`` becomes the page ``CHANGELOG.md`` (the site's Changelog);
- the docstrings' Sphinx roles (``:class:`X```, ``:func:`f```, ...), which mkdocstrings shows
  as written, become plain code in the API pages.

The files are added in ``on_files`` before any plugin sees the list (mkdocs-jupyter wraps the
notebooks there), so links to them are checked like links to any page or image in docs/.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
# (folder the files are found under, their paths in the site relative to it): each file keeps
# its own path below that folder, so src_dir/src_uri is the file itself. The files are plain
# mkdocs Files (not File.generated: mkdocs-jupyter's wrapper reads abs_src_path from src_dir)
OUTSIDE = [
    (ROOT / "analysis", "figures/*.png"),
    (ROOT / "analysis", "notebooks/*.ipynb"),
    (ROOT, "CHANGELOG.md"),
]
EXECUTED = "VALVESIM_DOCS_NOTEBOOKS"  # a folder of executed notebooks (valvesim figures OUT)


def outside() -> list:
    """OUTSIDE, the notebooks from $VALVESIM_DOCS_NOTEBOOKS's folder when it is set."""
    executed = os.environ.get(EXECUTED)
    if not executed:
        return OUTSIDE
    folder = Path(executed).resolve()
    if folder.name != "notebooks" or not sorted(folder.glob("*.ipynb")):
        raise SystemExit(f"{EXECUTED}={executed}: not a folder of notebooks named notebooks; "
                         "allowed: the folder that valvesim figures OUT writes (OUT/notebooks)")
    # as notebooks/NAME.ipynb: the folder's parent is the source folder
    return [OUTSIDE[0], (folder.parent, f"{folder.name}/*.ipynb"), OUTSIDE[2]]


@event_priority(100)  # before mkdocs-jupyter's on_files, which turns notebooks into pages
def on_files(files: Files, config) -> Files:
    for src_dir, pattern in outside():
        for path in sorted(src_dir.glob(pattern)):
            files.append(File(path.relative_to(src_dir).as_posix(), src_dir=str(src_dir),
                              dest_dir=config.site_dir,
                              use_directory_urls=config.use_directory_urls))
    return files


# a Sphinx role before inline code, as markdown renders ":func:`f`"
SPHINX_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const):(?=<code>)")


def on_page_content(html: str, page, config, files) -> str:
    return SPHINX_ROLE.sub("", html)

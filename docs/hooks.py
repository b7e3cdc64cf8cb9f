"""mkdocs hook: serve files that live outside docs/ without committing copies of them.

- ``analysis/figures/*.png`` become ``figures/NAME.png`` in the site (the committed figures
  that the experiment pages show);
- ``analysis/notebooks/*.ipynb`` become ``notebooks/NAME.ipynb`` (rendered by mkdocs-jupyter,
  not executed: ``valvesim figures OUT`` executes them);
- ``CHANGELOG.md`` becomes the page ``CHANGELOG.md`` (the site's Changelog).

The files are added in ``on_files`` before any plugin sees the list (mkdocs-jupyter wraps the
notebooks there), so links to them are checked like links to any page or image in docs/.
"""
from __future__ import annotations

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


@event_priority(100)  # before mkdocs-jupyter's on_files, which turns notebooks into pages
def on_files(files: Files, config) -> Files:
    for src_dir, pattern in OUTSIDE:
        for path in sorted(src_dir.glob(pattern)):
            files.append(File(path.relative_to(src_dir).as_posix(), src_dir=str(src_dir),
                              dest_dir=config.site_dir,
                              use_directory_urls=config.use_directory_urls))
    return files

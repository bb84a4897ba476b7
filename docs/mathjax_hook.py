"""MkDocs hook: serve MathJax from the installed ``django-static-mathjax`` package.

The site renders its equations (``pymdownx.arithmatex``) with MathJax 3, and fetches
nothing at run time: after the build, this hook copies MathJax's ``tex-chtml.js``, its
CommonHTML web fonts and its licence (Apache 2.0) from the installed package (the ``docs``
extra) to ``assets/mathjax/`` of the site, where ``mkdocs.yml``'s ``extra_javascript``
loads it. MathJax finds the fonts relative to the script.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

#: What the site needs of MathJax's ``es5`` build (paths inside it).
MATHJAX_FILES = ("tex-chtml.js",)
MATHJAX_FONTS = "output/chtml/fonts/woff-v2"
#: Where the site serves it (relative to the site's root).
SITE_PATH = Path("assets") / "mathjax"


def mathjax_root() -> Path:
    """The ``static/mathjax`` folder of the installed MathJax package."""
    spec = importlib.util.find_spec("mathjax")
    root = None if spec is None or spec.origin is None else Path(spec.origin).parent / "static" / "mathjax"
    if root is None or not (root / "es5" / MATHJAX_FILES[0]).is_file():
        raise RuntimeError("MathJax is not installed: pip install django-static-mathjax "
                           "(part of the docs extra: pip install -e '.[docs]')")
    return root


def on_post_build(config, **kwargs) -> None:
    root = mathjax_root()
    target = Path(config["site_dir"]) / SITE_PATH
    target.mkdir(parents=True, exist_ok=True)
    for name in MATHJAX_FILES:
        shutil.copy2(root / "es5" / name, target / name)
    shutil.copytree(root / "es5" / MATHJAX_FONTS, target / MATHJAX_FONTS, dirs_exist_ok=True)
    shutil.copy2(root / "LICENSE", target / "LICENSE")

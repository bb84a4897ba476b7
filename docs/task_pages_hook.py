"""MkDocs hook: every task page (``docs/tasks/<task>.md``) in the navigation's "Environments".

``mkdocs.yml`` lists the pages of the first tasks in their order; a task page it does not list
(a new task's) is added after them, by name, so a new task's page needs no edit of
``mkdocs.yml``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: the navigation section of the task pages
SECTION = "Environments"
TASK_PAGES = Path(__file__).resolve().parent / "tasks"


def with_every_task_page(nav: list[Any], pages: list[str]) -> list[Any]:
    """``nav`` with each of ``pages`` (``tasks/<task>.md``) that its :data:`SECTION` lacks appended."""
    for item in nav:
        if isinstance(item, dict) and SECTION in item:
            section = item[SECTION]
            listed = {path for entry in section
                      for path in (entry.values() if isinstance(entry, dict) else [entry])}
            section += [{Path(page).stem: page} for page in pages if page not in listed]
    return nav


def on_config(config: Any, **kwargs: Any) -> Any:
    pages = [f"tasks/{page.name}" for page in sorted(TASK_PAGES.glob("*.md"))]
    if config.get("nav"):
        config["nav"] = with_every_task_page(config["nav"], pages)
    return config

"""The effects of the simulator's channels (:mod:`mrenvs.core.channels`), one module each.

Every module of this package is loaded with it, and each effect class it defines is known to
every task from then on: a new effect is a new module here, with no task edit. The
observation effects, in the order they apply: ``bias``, ``noise``, ``quantize``, ``dropout``,
``delay``, ``delay_jitter``; the message effects: ``loss``, then ``delay``.
"""

from __future__ import annotations

import importlib
import pkgutil

for _module in sorted(m.name for m in pkgutil.iter_modules(__path__)):
    importlib.import_module(f"{__name__}.{_module}")

"""import-linter contract types used by ``[tool.importlinter]`` in ``pyproject.toml``.

``pattern_layers``: a ``layers`` contract in which a module may be named by a pattern
(:func:`fnmatch.fnmatchcase`, e.g. ``*_v0``), so that a new task's versioned module
(``mrenvs/<task>_v<N>.py``) takes its layer without an edit of the contracts. A pattern stands
for every child of each container that it matches and that neither a plain name of the
contract nor an earlier pattern (in layer order, top first) claims; it may match nothing.
Everything else, ``exhaustive`` included, is import-linter's own ``layers`` contract.

``lint-imports`` finds this module because it puts the working directory (the repository root)
on the path.
"""

from __future__ import annotations

import fnmatch
from typing import Any

from importlinter.contracts.layers import Layer, LayersContract, ModuleTail
from importlinter.domain.helpers import module_expressions_to_modules

_PATTERN_CHARS = set("*?[")


def is_pattern(name: str) -> bool:
    """Whether a module tail is a pattern rather than a name."""
    return bool(_PATTERN_CHARS & set(name))


class PatternLayersContract(LayersContract):
    type_name = "pattern_layers"

    def check(self, graph: Any, verbose: bool, **kwargs: Any) -> Any:
        containers = {m.name for m in module_expressions_to_modules(graph, self.containers or [])}
        children = sorted({child.rsplit(".", 1)[1] for c in containers for child in graph.find_children(c)})
        claimed = {t.name for layer in self.layers for t in layer.module_tails if not is_pattern(t.name)}
        layers = []
        for layer in self.layers:
            tails = set()
            for tail in layer.module_tails:
                if not is_pattern(tail.name):
                    tails.add(tail)
                    continue
                matched = [c for c in children if fnmatch.fnmatchcase(c, tail.name) and c not in claimed]
                claimed.update(matched)
                tails.update(ModuleTail(name=m, is_optional=True) for m in matched)
            if tails:
                layers.append(Layer(tails, is_independent=layer.is_independent))
        self.layers = layers
        return super().check(graph, verbose, **kwargs)

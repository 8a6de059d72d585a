"""A griffe extension for the API reference: Sphinx cross-reference roles in docstrings as code.

SB3-style docstrings write references as Sphinx roles (``:class:`~robot_envs.scene.CupHandoverScene```), which
Markdown would show with the role's name in front. This turns each into the name in code type (the last part
for a ``~`` reference, as Sphinx shows it). Loaded by ``mkdocs.yml``'s mkdocstrings handler.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|obj|exc|const|ref|term):`([~!]?)([^`<]+?)(?:\s*<[^>`]+>)?`")


def _replace(match: re.Match[str]) -> str:
    prefix, target = match.group(1), match.group(2).strip()
    return f"`{target.rsplit('.', 1)[-1] if prefix == '~' else target}`"


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring as Markdown code."""

    def on_object(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(_replace, obj.docstring.value)

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        # the top package's own docstring (on_object covers the objects inside it)
        self.on_object(obj=pkg)

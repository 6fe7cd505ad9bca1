"""MkDocs hook: an API page lists a package's public names where they are defined.

A page holds one line ``<!-- public-api: warehouse_marl.training -->``; at build time it becomes the
package's docstring followed by one mkdocstrings block per name in the package's ``__all__``, each
at the module that defines it. The pages then follow the code as modules move or names are added,
and lazily exported names (``warehouse_marl.training``'s, ``RwareParallelEnv``), which a static
reading of the package cannot see, are documented too. A name defined in another documented package
(``warehouse_marl.algorithms.EnvInfo``) links to that package's page instead of repeating it.
"""

from __future__ import annotations

import importlib
import inspect
import re

PLACEHOLDER = re.compile(r"^<!-- public-api: (?P<package>[\w.]+) -->$", re.MULTILINE)
PAGES = {"warehouse_marl.envs": "envs.md", "warehouse_marl.modules": "modules.md",
         "warehouse_marl.algorithms": "algorithms.md", "warehouse_marl.training": "training.md",
         "warehouse_marl.reporting": "reporting.md"}


def _home_package(module_name: str) -> str | None:
    """The documented package a module belongs to (the longest matching prefix)."""
    matches = [package for package in PAGES if module_name == package or module_name.startswith(package + ".")]
    return max(matches, key=len) if matches else None


def _blocks(package_name: str) -> str:
    package = importlib.import_module(package_name)
    names = list(getattr(package, "__all__", []))
    if not names:
        raise ValueError(f"{package_name} has no __all__: the API page cannot list its public names")
    lines = [f"::: {package_name}", "    options:", "      members: false", "      show_root_heading: false", ""]
    for name in names:
        value = getattr(package, name)
        if inspect.isclass(value) or inspect.isfunction(value):
            home = _home_package(value.__module__)
            if home is not None and home != package_name:
                lines += [f"## {name}", "", f"Re-exported from `{home}`: see [{home}]({PAGES[home]}#{value.__module__}.{value.__qualname__}).", ""]
                continue
            path = f"{value.__module__}.{value.__qualname__}"
        else:  # a constant: documented through the package, where griffe finds its assignment
            path = f"{package_name}.{name}"
        lines += [f"::: {path}", "    options:", "      show_root_heading: true", "      show_root_full_path: false",
                  "      heading_level: 2", ""]
    return "\n".join(lines)


def on_page_markdown(markdown: str, page, config, files) -> str:
    return PLACEHOLDER.sub(lambda match: _blocks(match.group("package")), markdown)

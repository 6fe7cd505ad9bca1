"""The pattern of paths that would tie a committed file to the machine that made it (a home or
temporary directory, a checkout), shared by the checks of committed results and stored notebooks.

The pattern is assembled from directory names, so this file itself names no machine's path."""

import re

# Top-level directories (and nested ones) under which a path belongs to one machine.
MACHINE_DIRECTORIES = ("home", "root", "tmp", "var/folders", "private/var", "work", "Users")
MACHINE_PATH = re.compile("(" + "|".join(re.escape(f"/{name}/") for name in MACHINE_DIRECTORIES)
                          + r"|[A-Za-z]:\\\\Users\\\\)")

"""The pattern of paths that would tie a committed file to the machine that made it (a home or
temporary directory, a checkout), shared by the checks of committed results and stored notebooks."""

import re

MACHINE_PATH = re.compile(r"(/home/|/root/|/tmp/|/var/folders/|/private/var/|/work/|/Users/|[A-Za-z]:\\\\Users\\\\)")

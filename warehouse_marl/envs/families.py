"""Imports the environment families shipped with warehouse-marl, registering them with the seam.

Each family's own heavy dependencies (mpe2, vmas, mlagents-envs) are imported only when one of its envs is built.
"""

from warehouse_marl.envs import mpe, unity, vmas  # noqa: F401  (registration)
from warehouse_marl.envs.continuous import family as continuous_family  # noqa: F401  (registration)
from warehouse_marl.envs.rware import family  # noqa: F401  (registration)

"""Imports the environment families shipped with warehouse-marl, registering them with the seam.

The envs package imports this module, so importing anything from ``warehouse_marl.envs`` fills
:data:`~warehouse_marl.envs.seam.FAMILIES`; the seam never imports a family (families depend on the
seam, not the reverse). Each family's own heavy dependencies (mpe2, vmas, mlagents-envs) are imported
only when one of its envs is built.
"""

from warehouse_marl.envs import mpe, unity, vmas  # noqa: F401  (registration)
from warehouse_marl.envs.continuous import family as continuous_family  # noqa: F401  (registration)
from warehouse_marl.envs.rware import family  # noqa: F401  (registration)

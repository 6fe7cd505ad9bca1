"""PettingZoo's Multi-agent Particle Environments (``mpe2``) through TorchRL; mpe2 is imported on first use."""

from warehouse_marl.envs.mpe.family import MpeFamily, MpeSettings

__all__ = ["MpeEnv", "MpeFamily", "MpeSettings", "make_torchrl_mpe"]


def __getattr__(name: str):
    if name in ("MpeEnv", "make_torchrl_mpe"):
        from warehouse_marl.envs.mpe import env

        return getattr(env, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

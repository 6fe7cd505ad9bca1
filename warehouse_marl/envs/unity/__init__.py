"""Unity ML-Agents scenes through TorchRL's ``UnityMLAgentsWrapper``; mlagents-envs is imported on first use."""

from warehouse_marl.envs.unity.family import UnityFamily, UnitySettings

__all__ = ["UnityFamily", "UnitySettings", "UnityWarehouseEnv"]


def __getattr__(name: str):
    if name == "UnityWarehouseEnv":
        from warehouse_marl.envs.unity import env

        return env.UnityWarehouseEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

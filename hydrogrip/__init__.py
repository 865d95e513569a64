"""hydrogrip: a lumped dynamic simulator of a hydraulically-driven soft robotic gripper.

Layers (imports point one way): ``hydrogrip`` (CLI, scenes, plots) → ``hydrogrip.fmu`` →
``hydrogrip.controllers`` → ``hydrogrip.dynamics``.
"""

__all__ = ["plant_iosys"]

__version__ = "0.1.0"


def __getattr__(name):
    # lazy: ``hydrogrip.plant_iosys`` imports the plant and python-control only when first used
    if name == "plant_iosys":
        from hydrogrip.iosys import plant_iosys

        return plant_iosys
    raise AttributeError(f"module 'hydrogrip' has no attribute {name!r}")

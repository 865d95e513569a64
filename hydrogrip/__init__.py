"""hydrogrip: a lumped dynamic simulator of a hydraulically-driven soft robotic gripper.

Layers (imports point one way): ``hydrogrip`` (CLI, scenes, plots) → ``hydrogrip.fmu`` →
``hydrogrip.controllers`` → ``hydrogrip.dynamics``.
"""

__version__ = "0.1.0"

"""`juicer_dp`: language-conditioned diffusion policy (JUICER + ScalingUp) in LeRobot's plugin layout.

Only the configuration is imported here, so `import lerobot_juicer.policies.juicer_dp` stays light;
LeRobot imports `modeling_juicer_dp` and `processor_juicer_dp` by naming convention when it needs them.
"""

from .configuration_juicer_dp import JuicerDPConfig

__all__ = ["JuicerDPConfig"]

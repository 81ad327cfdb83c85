"""The tracking task for agents: one task (``task``) and its framework adapters.

``task.TrackingTask`` defines the observation, action, reward and termination once;
``dm_env.TrackingEnvironment`` and ``gymnasium.TrackingEnv`` adapt it. Importing this package
registers ``ssmr/Tracking-v0`` with Gymnasium when the ``gym`` extra is installed (Gymnasium
1.x loads no plug-ins by itself; ``gymnasium.make("ssmr_mj.envs:ssmr/Tracking-v0")`` imports
this package first).
"""

GYMNASIUM_ID = "ssmr/Tracking-v0"
"""The Gymnasium id of the tracking task (versioned: its behaviour never changes)."""


def register_gymnasium() -> bool:
    """Registers ``GYMNASIUM_ID`` (lazily: the environment module loads on ``make``).

    Returns:
        False if Gymnasium is not installed, else True (also when already registered).
    """
    try:
        import gymnasium
    except ImportError:
        return False
    if GYMNASIUM_ID not in gymnasium.registry:
        gymnasium.register(id=GYMNASIUM_ID, entry_point="ssmr_mj.envs.gymnasium:TrackingEnv")
    return True


register_gymnasium()

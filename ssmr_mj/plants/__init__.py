"""The plants a controller drives.

Here live the plant interface and initial state (``base``), the MuJoCo simulation (``mujoco``),
the analytic reference plant (``reference``), the observation both return (``observation``) and
``make_plant``, which builds one by name (``factory``). Faults wrap a plant: see
``ssmr_mj.faults``.
"""

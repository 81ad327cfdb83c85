"""The robot and its scene.

Here live the parameters (every number of the model, with its source), the names of bodies,
joints and sensors, the MJCF builder (``model``), the scene that puts the robot on a terrain
(``scene``), the MJCF snapshot export and the suspension study.
"""

"""Collision classes shared by the robot, the apartment and the objects.

MuJoCo lets two geoms touch when ``(contype1 & conaffinity2) or (contype2 & conaffinity1)``.
The bits below give: robot vs furniture and objects, objects vs everything,
furniture vs objects and robot; but never robot vs robot (the Stretch's nested
arm boxes overlap by design), robot vs floor (the planar base keeps its height),
or static furniture vs static furniture.
"""

FURNITURE = 1 << 0
FLOOR = 1 << 1
ROBOT = 1 << 2
OBJECT = 1 << 3

FURNITURE_HITS = ROBOT | OBJECT
FLOOR_HITS = OBJECT
ROBOT_HITS = FURNITURE | OBJECT
OBJECT_HITS = FURNITURE | FLOOR | ROBOT | OBJECT

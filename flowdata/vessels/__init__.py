"""Vessels around the robot, built on ``flowdata.bie``: the straight vessel of the stored
set (``straight``: ``solve_vessel``, resolutions, the near-contact layout), several bodies in
a straight vessel (``scene``) and the finite curved vessel with a bump (``curved``).
"""

"""The room of the 3D solver (issue "3D flow: a free sphere in a cylindrical vessel"): a
force- and torque-free sphere in a straight circular tube with Poiseuille flow. Empty until
that solver lands; it will sit beside ``flowdata.vessels`` and build on its own quadrature.
"""

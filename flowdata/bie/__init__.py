"""Boundary integrals of 2D Stokes flow: the kernels (``stokes``), quadrature on closed
curves (``quadrature``), bodies and walls (``geometry``, ``shapes``) and the dense
single-layer solver with force and torque balance (``solver``). The bottom layer of
flowdata: it knows no vessel and no dataset.
"""

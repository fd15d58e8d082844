"""Warp device code of ``escape`` (installed as ``escape.kernels``).

Only ``@wp.func`` / ``@wp.kernel`` definitions live here: potentials, the counter-based RNG,
the noise increments and the escape kernel. Host code is in the ``escape`` package.
"""

"""How a scene moves: the time element, the impact law, the block system, one step, the driver.

The paper's time discretisation (sections 4-5): the quadratic time element, the two
complementarity problems of a step, the velocity jumps. Imports ``model`` and ``lcp``, never ``apps``.
"""

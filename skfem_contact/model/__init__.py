"""What a scene is made of: materials, forms, bodies, obstacles, contact geometry, scenes and meshes.

The paper's model (Huh & Kwak 1991, sections 2-3): elastic bodies on a floating frame,
check points and their linearised gap rows. Nothing here knows about time stepping.
"""

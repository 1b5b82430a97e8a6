"""rvspec: formal specifications compiled into runtime monitors for robot control.

The pipeline reads in one direction: grammar -> parse tree (``parser``) ->
IR (``build``, ``ir``) -> passes (``passes``) -> Python source (``codegen``)
-> a standalone generated module. ``compile`` drives it.
"""

__version__ = "0.1.0"

"""rvspec: formal specifications compiled into runtime monitors for robot control.

The pipeline reads in one direction, one package a stage:

- ``lang``: grammar -> parse tree -> IR -> passes (resolve, desugar, share), and the linter;
- ``semantics``: the reference semantics, the oracles the generated monitors are tested against;
- ``codegen``: IR -> a standalone Python monitor module (``codegen.compile`` drives the pipeline);
- ``check``: traces, bags and logs checked by the generated monitors;
- ``nav``: the navigation stack (mission, route and trajectory layers) and the simulator;
- ``sweep``: many runs over seeds and settings;
- ``cli``: the command line over all of them.

The compiler's entry points are ``rvspec.codegen.compile.load_spec(path)`` (the generated
module, imported) and ``compile_file(path)`` (its source). This module holds the version only,
so that every stage can read it without importing another.
"""

__version__ = "0.1.0"

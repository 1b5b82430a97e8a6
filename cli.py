"""Run the rvspec command line from a source checkout: ``python cli.py --help``.

The installed console script ``rvspec`` is the same program (rvspec.cli:main).
"""

from rvspec.cli import main

if __name__ == "__main__":
    main()

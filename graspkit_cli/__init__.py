"""The ``graspkit`` console script, kept light: this package imports only the standard
library at import time; each subcommand imports the packages it needs (torch, open3d, MuJoCo,
Rerun, Ray) inside its ``run``, so ``graspkit generate --help`` loads none of them.

One module per subcommand, each with ``add_parser(subparsers)`` and ``run(args) -> int``.
Exit codes, the same for every subcommand: 0 done, 1 some object failed or found no grasp
(the output says which), 2 bad arguments or inputs.  See docs/design.md, "CLI".
"""

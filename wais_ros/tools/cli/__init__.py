"""The ``wais`` command: one module per subcommand, each a thin layer over library calls."""

import argparse
from typing import TypeAlias

#: what each subcommand's ``register`` adds its parser to (generic in typeshed only: quoted)
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"

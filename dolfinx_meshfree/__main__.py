"""``python -m dolfinx_meshfree`` = the ``dolfinx-meshfree`` command."""

import sys

from dolfinx_meshfree.cli import main

sys.exit(main())

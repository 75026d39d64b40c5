"""``python -m shakehead.headmesh [PATH]``: regenerate the default scene's head mesh."""

import sys

from .mesh.head import main

if __name__ == "__main__":
    sys.exit(main())

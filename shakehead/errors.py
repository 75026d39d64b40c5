"""The one exception family of shakehead.

Every error a user can cause (a bad scene file, a bad mesh, a bad flag, an
unusable render setup) is a :class:`ShakeheadError`; the command-line entry
points print its message as one line and exit with code 2. Anything else is
a bug of ours and keeps its traceback.
"""


class ShakeheadError(Exception):
    """Base class: a problem with the user's input or environment."""


class SceneError(ShakeheadError):
    """The scene file is missing, malformed or holds an invalid value; ``key`` ("section.key") and
    ``reason`` (what would be valid) say which and why, where one key is to blame."""

    key: str | None = None
    reason: str | None = None


class MeshError(ShakeheadError):
    """The mesh file is missing, unreadable, empty or degenerate."""


class RenderError(ShakeheadError):
    """The render cannot run as asked (variant, output folder, ...)."""


class UsageError(ShakeheadError):
    """A command-line flag has an invalid value."""


class Interrupted(KeyboardInterrupt):
    """A job stopped by SIGINT or SIGTERM after finishing what it had started; ``exit_code`` is
    128 + the signal number (130 for Ctrl-C, 143 for SIGTERM)."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.message, self.signum = message, signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def __str__(self) -> str:
        return self.message

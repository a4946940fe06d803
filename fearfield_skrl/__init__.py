"""Fear Field for skrl: a shield with a learned dynamics model and adaptive constraints.

Importing the package registers ``fearfield/FrozenLakeShift-v0`` with Gymnasium.
"""

from importlib.metadata import PackageNotFoundError, version

from fearfield_skrl import envs  # noqa: F401  (registers the environment)

try:
    __version__ = version("fearfield-skrl")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"

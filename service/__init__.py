"""arcball-render: mouse drags on an arcball → quaternion keyframes → USD → EXR frames."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("arcball-render")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0"

__all__ = ["__version__"]

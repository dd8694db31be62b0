"""The Blender tests that drive the viewer use the private Xvfb of the viewer tests."""

from tests.ui.conftest import xdisplay  # noqa: F401  (a fixture: pytest finds it by name)

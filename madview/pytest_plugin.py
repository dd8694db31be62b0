"""The old home of madview's pytest plugin, kept for environments whose installed
``pytest11`` entry point still names ``madview.pytest_plugin`` (an editable install made
before the plugin moved to :mod:`madview.qa.pytest_plugin`; reinstalling updates it).
Only one of the two is ever registered. Loads no GL, like the plugin itself."""

from madview.qa.pytest_plugin import *  # noqa: F403
from madview.qa.pytest_plugin import madview_session, madview_snapshot  # noqa: F401

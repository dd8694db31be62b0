"""Authoring tools that are not runtime code: the demo fleet generator (run by ``make assets``)."""

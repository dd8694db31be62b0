"""madview: a previewer for Homeworld (1999) .MAD mesh animations."""

__version__ = "0.1.0"

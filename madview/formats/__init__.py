"""Pure readers and writers, one module per format. No GL here."""

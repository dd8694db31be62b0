"""pytest plugin registered by the madview package (screenshot regression fixtures)."""

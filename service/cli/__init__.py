"""The ``arcball-render`` command line."""

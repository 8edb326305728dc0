"""The cluster bed: separate hosts made of network namespaces (``make cluster``)."""

"""Mirror of ``rps.utilities`` (rps 2.1.0): barrier certificates, controllers, transformations,
misc, graph (and ``sensors``, whose functions raise ``NotImplementedError`` in the shim)."""

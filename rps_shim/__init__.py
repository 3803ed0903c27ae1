"""rps_shim: a faithful, fast local stand-in for the Robotarium simulator ``rps`` 2.1.0."""

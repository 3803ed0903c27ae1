"""Fixture: reads a config with tomllib (Python 3.11+; the server runs 3.10)."""

import tomllib

print(tomllib.loads("a = 1"))

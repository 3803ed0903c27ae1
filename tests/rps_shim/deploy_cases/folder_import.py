"""Fixture: imports a helper from a folder (helpers/util.py), which cannot be uploaded."""

from helpers.util import GAIN

print(GAIN)

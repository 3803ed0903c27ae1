"""Fixture subpackage (nothing imported here)."""

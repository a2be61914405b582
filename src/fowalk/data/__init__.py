"""Packaged reference data for fowalk (human gait curves; see human_gait/SOURCE.md)."""

"""Viewing: rerun streaming and matplotlib figures. Reads result objects; numerics never import this."""

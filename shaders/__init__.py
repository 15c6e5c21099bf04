"""Builders of Pelt's node materials (EEVEE first, Cycles compatible)."""

"""Elasticity, surface regularisers, collision penalties, contacts, self-collision and tet meshing."""

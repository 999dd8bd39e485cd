"""The viser 3D scenes of Stealthnav."""

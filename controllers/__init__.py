"""Suspension controllers (installed as pals_mj.controllers): runtime, synthesis, files."""

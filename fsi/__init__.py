"""fsi: 2D fluid-structure interaction, weakly compressible SPH + large-deformation FEM,
coupled monolithically through node-to-segment contact (see README.md)."""

__version__ = "0.1.0"

//! solidtex isotropic remeshing to a target edge length, feature-preserving, on the input surface.

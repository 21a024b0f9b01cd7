//! solidtex solid textures: procedural height fields f(p), masks, and the texture stage.

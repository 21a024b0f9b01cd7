//! solidtex vertex setup: one displacement direction per vertex, smooth near sharp edges.

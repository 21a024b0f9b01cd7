//! solidtex quadric edge-collapse decimation with a certified geometric tolerance.

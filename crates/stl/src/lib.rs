//! solidtex STL I/O: fast binary/ASCII STL reading with exact vertex welding, atomic writing.

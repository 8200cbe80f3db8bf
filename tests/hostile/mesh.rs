//! Hostile meshes: glTF node graphs, accessors and buffers, PLY files.

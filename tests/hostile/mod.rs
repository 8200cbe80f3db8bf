//! Hostile and careless inputs (issue 21): every mutant of a mesh, a
//! capture set or a cube file gives exit 0, 1 or 2 and at most one line on
//! stderr, never a panic, a crash or unbounded memory.

mod capture;
mod containers;
mod mesh;
mod overwrite;

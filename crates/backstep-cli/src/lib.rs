//! The figures of the `backstep` command line (PNG and SVG with a bundled font), as a library
//! for the examples and for users who draw their own runs in the command line's style.

pub mod plots;

//! The integration tests of hansel-eval, in one binary (one link instead of one per file).

mod cameras;
mod closed_loop;
mod episodes_file;
mod generalisation;
mod scoring;

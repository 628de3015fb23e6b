//! The integration tests of hansel-sim, in one binary (one link instead of one per file).

mod corner_radii;
mod episodes;
mod files;
mod gen;
mod hostile;
mod render_truth;
mod sensor_noise;

// Counts each test thread's own allocations (the `hostile` tests' memory bound).
#[global_allocator]
static ALLOC: hansel_test_support::alloc::CountingAllocator =
    hansel_test_support::alloc::CountingAllocator;
